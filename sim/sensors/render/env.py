"""Process environment for off-screen rendering, set before pyrender/OpenGL is imported.

* ``PYOPENGL_PLATFORM=egl``: Mesa's software EGL (llvmpipe); no display needed.
* ``MESA_SHADER_CACHE_DIR``: a project folder, not the user's home.
* ``LP_NUM_THREADS``: llvmpipe's rasteriser threads. Two rendering processes on two cores
  gain little unless each uses one thread.
* ``ENCSIM_CV_THREADS``: OpenCV's threads in the detector (overrides ``[detector]
  num_threads``, sim/perception.py), 1 in a worker that shares the machine with others.
* ``ENCSIM_WORKER_THREADS``: ``1`` or ``0`` forces one thread per campaign worker on or off
  (default: on when more than one worker runs), for measuring both ways (bench/bench_campaign.py).
* ``ENCSIM_RENDER_SIDE_THREAD``: ``0`` in a one-thread worker: the renderer then computes the
  clear sky's samples in its own thread instead of beside the ground's draw (``[render]
  sky_fill_thread``; the same bytes either way), so that a worker uses one core.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["CACHE_DIR", "worker_env", "apply_render_env", "single_thread_workers", "side_thread_allowed"]

CACHE_DIR = Path(os.environ.get("ENCSIM_CACHE_DIR", Path(__file__).resolve().parents[3] / ".cache"))


def worker_env(single_thread: bool = False) -> dict[str, str]:
    env = {"PYOPENGL_PLATFORM": "egl", "MESA_SHADER_CACHE_DIR": str(CACHE_DIR / "mesa")}
    if single_thread:
        env["LP_NUM_THREADS"] = "1"
        env["OMP_NUM_THREADS"] = "1"
        env["NUMBA_NUM_THREADS"] = "1"
        env["ENCSIM_CV_THREADS"] = "1"
        env["ENCSIM_RENDER_SIDE_THREAD"] = "0"
    return env


def side_thread_allowed() -> bool:
    """Whether this process may run a renderer's helper thread beside its draws (not in a
    one-thread campaign worker: ``ENCSIM_RENDER_SIDE_THREAD=0``)."""
    return os.environ.get("ENCSIM_RENDER_SIDE_THREAD", "").strip() != "0"


def single_thread_workers(n_workers: int) -> bool:
    """Whether campaign workers run with one thread each: when more than one runs, unless
    ``ENCSIM_WORKER_THREADS`` says otherwise (``1``: always, ``0``: never)."""
    forced = os.environ.get("ENCSIM_WORKER_THREADS", "").strip()
    if forced in ("0", "1"):
        return forced == "1"
    return n_workers > 1


def apply_render_env(single_thread: bool = False) -> None:
    """Set the variables in this process (only those not already set by the user)."""
    for k, v in worker_env(single_thread).items():
        os.environ.setdefault(k, v)
    (CACHE_DIR / "mesa").mkdir(parents=True, exist_ok=True)
