"""The intruder contrast's per-face loop, compiled (numba): sim/sensors/appearance.py
``IntruderAppearance``.

Per face of the airframe: its normal rotated into NED by the intruder's attitude, its
facing (the cosine between the normal and the line of sight back to the camera), its
weight (facing times area, zero when turned away) and its Lambertian luminance — the
renderer's own formula, :func:`sim.sensors.render.scene.lambertian_luminance_kcd`, compiled
here — summed into ``(sum w L, sum w)``. numpy's products and sums (BLAS, pairwise) group
and fuse their terms differently from these left-to-right loops, so the contrast agrees
with the numpy formulas to rounding (1e-12 relative), not to the bit;
``tests/test_fast_paths.py`` compares them. Imported with the first appearance model.
"""

from __future__ import annotations

import numba

from sim.sensors.render.scene import lambertian_luminance_kcd

__all__ = ["weighted_face_luminance"]

_face_luminance = numba.njit(cache=True)(lambertian_luminance_kcd)


@numba.njit(cache=True)
def weighted_face_luminance(normals_body, areas, albedo, rot_ned_from_body_i, u_n, u_e, u_d, sun_n, sun_e, sun_d,
                            direct_normal_klx, diffuse_half_klx, ground_half_klx):
    """``(sum of w L, sum of w)`` over the faces (``normals_body`` (N, 3) unit outward normals,
    body axes; ``areas`` (N,) m^2; ``albedo`` (N,)) of the intruder in the attitude
    ``rot_ned_from_body_i`` (3, 3), seen along the unit line of sight ``u`` (NED, camera to
    intruder), lit by the sun in the unit direction ``sun`` and the illuminances of
    :func:`sim.sensors.render.scene.lambertian_luminance_kcd`."""
    r = rot_ned_from_body_i
    sw = 0.0
    swl = 0.0
    for j in range(normals_body.shape[0]):
        b0, b1, b2 = normals_body[j, 0], normals_body[j, 1], normals_body[j, 2]
        n0 = b0 * r[0, 0] + b1 * r[0, 1] + b2 * r[0, 2]
        n1 = b0 * r[1, 0] + b1 * r[1, 1] + b2 * r[1, 2]
        n2 = b0 * r[2, 0] + b1 * r[2, 1] + b2 * r[2, 2]
        facing = -(n0 * u_n + n1 * u_e + n2 * u_d)  # > 0: the face looks back at the camera
        w = facing * areas[j] if facing > 0.0 else 0.0
        lum = _face_luminance(n0 * sun_n + n1 * sun_e + n2 * sun_d, -n2, albedo[j], direct_normal_klx, diffuse_half_klx, ground_half_klx)
        sw += w
        swl += w * lum
    return swl, sw
