"""The silhouette projector's per-frame loop, compiled (numba): every camera's extent of the
posed intruder vertices in one pass (sim/core/camera.py ``SilhouetteProjector``).

The arithmetic is :func:`sim.core.camera.silhouette_box`'s, written out per vertex: the
intruder's vertices posed in NED, relative to the own aircraft, rotated into each camera
(its mounting times the own attitude) and projected with the pinhole ``f X / Z``, ``f Y / Z``.
numpy's matrix products go through BLAS, whose kernels may fuse a multiply and an add (one
rounding instead of two) and group the three terms differently; here each dot product is
summed left to right. So the extents agree with silhouette_box's to rounding (1e-12 of a
pixel at these sizes), not to the bit; ``tests/test_fast_paths.py`` compares them.

Imported on first use (the projector's constructor), so that a process without encounters
does not load numba. Its arrays are all writable and C-ordered (one compiled specialisation).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["project_extents"]


@numba.njit(cache=True)
def project_extents(vertices_body_m, rot_ned_from_body_i, pi_n, pi_e, pi_d, po_n, po_e, po_d, mounts, r_cb, focal_px, out):
    """Fill ``out`` (k, 5): per camera ``(behind, x_min, x_max, y_min, y_max)`` in pixels
    relative to the principal point; ``behind`` is 1.0 when a vertex lies at z <= 1e-6 in
    that camera (the extents are then not meaningful), and the extents are NaN when a
    projected coordinate is NaN (numpy's min and max propagate NaN).

    ``vertices_body_m`` (N, 3) body axes; ``rot_ned_from_body_i`` (3, 3) the intruder's
    attitude; ``pi_*`` and ``po_*`` the intruder's and the own aircraft's NED position (m); ``mounts`` (3k, 3) the cameras' mounting rotations stacked (camera from
    camera-style body); ``r_cb`` (3, 3) camera-style body from NED of the own attitude.
    """
    k = mounts.shape[0] // 3
    n = vertices_body_m.shape[0]
    cam = np.empty((k, 3, 3))
    nan_seen = np.zeros(k, dtype=np.bool_)
    for c in range(k):
        for a in range(3):
            m0, m1, m2 = mounts[3 * c + a, 0], mounts[3 * c + a, 1], mounts[3 * c + a, 2]
            for b in range(3):
                cam[c, a, b] = m0 * r_cb[0, b] + m1 * r_cb[1, b] + m2 * r_cb[2, b]
        out[c, 0] = 0.0
        out[c, 1] = math.inf
        out[c, 2] = -math.inf
        out[c, 3] = math.inf
        out[c, 4] = -math.inf
    r = rot_ned_from_body_i
    for i in range(n):
        v0, v1, v2 = vertices_body_m[i, 0], vertices_body_m[i, 1], vertices_body_m[i, 2]
        p0 = (v0 * r[0, 0] + v1 * r[0, 1] + v2 * r[0, 2] + pi_n) - po_n
        p1 = (v0 * r[1, 0] + v1 * r[1, 1] + v2 * r[1, 2] + pi_e) - po_e
        p2 = (v0 * r[2, 0] + v1 * r[2, 1] + v2 * r[2, 2] + pi_d) - po_d
        for c in range(k):
            z = cam[c, 2, 0] * p0 + cam[c, 2, 1] * p1 + cam[c, 2, 2] * p2
            if z <= 1e-6:
                out[c, 0] = 1.0
                continue
            x = focal_px * ((cam[c, 0, 0] * p0 + cam[c, 0, 1] * p1 + cam[c, 0, 2] * p2) / z)
            y = focal_px * ((cam[c, 1, 0] * p0 + cam[c, 1, 1] * p1 + cam[c, 1, 2] * p2) / z)
            if x != x or y != y:
                nan_seen[c] = True
                continue
            if x < out[c, 1]:
                out[c, 1] = x
            if x > out[c, 2]:
                out[c, 2] = x
            if y < out[c, 3]:
                out[c, 3] = y
            if y > out[c, 4]:
                out[c, 4] = y
    for c in range(k):
        if nan_seen[c]:
            for j in range(1, 5):
                out[c, j] = math.nan
