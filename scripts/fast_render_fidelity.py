"""Fidelity of the fast rendering path against the straightforward full draw.

Flies the rendered closed loop of a scenario (default paper_close) with the fast path, and at
every compared camera frame (true range within --min-range-m..--max-range-m) also renders the
same states in full (``[render] fast_path = false``) with a copy of the same noise generator,
then compares the delivered 8-bit frames and the detector's outputs on both.

    python scripts/fast_render_fidelity.py [--scenario paper_close] [--presets clear broken_clouds]
        [--seed 1] [--stride 1] [--duration-s 40]

Prints per preset and overall: frames compared, mean absolute difference (DN; mean and worst
frame), the fraction of pixels within 2 DN (all frames together and the worst frame), and the
fraction of frames whose detections agree (same number, every box within 0.25 px in x, y, S_x,
S_y). The last stdout line is one JSON object with the figures.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from sim.sensors.render.renderer import Renderer  # noqa: E402,F401  (sets PYOPENGL_PLATFORM first)

import numpy as np  # noqa: E402

BOX_TOL_PX = 0.25


def same_detections(a, b, tol=BOX_TOL_PX) -> bool:
    if len(a.detections) != len(b.detections):
        return False
    for x, y in zip(sorted(a.detections, key=lambda d: (d.x_px, d.y_px)), sorted(b.detections, key=lambda d: (d.x_px, d.y_px))):
        if max(abs(x.x_px - y.x_px), abs(x.y_px - y.y_px), abs(x.sx_px - y.sx_px), abs(x.sy_px - y.sy_px)) > tol:
            return False
    return True


def run_preset(ctx, scenario, preset: str, seed: int, stride: int, min_range_m: float, max_range_m: float) -> dict:
    from detector import Detector, mount_from
    from sim.loop import run_encounter
    from sim.perception import scenario_renderer
    from sim.sensors.render.fast import RenderConfig

    scene = replace(scenario.scene, preset=preset, **scenario.scene.PRESETS[preset])
    # The cameras drawn and finished one after the other, so that the loop's frames pass through
    # r.render_frame (hooked below); the overlapped sensor gives the same frames (tests/test_fast_render.py).
    sc = replace(scenario, seed=seed, sections={**scenario.sections, "scene": scene, "render": RenderConfig(fast_path=True, overlap_cameras=False)})
    r = scenario_renderer(sc, ctx)
    det = Detector(sc.detector)
    mounts = {n: mount_from(r.camera(n), n) for n in r.cameras}
    fast_cfg, full_cfg = r.render_cfg, RenderConfig(fast_path=False, overlap_cameras=False)
    rows = []
    counter: dict[str, int] = {}
    render_fast = r.render_frame

    def compared(own, intruder, camera_name, rng=None, **kw):
        k = counter[camera_name] = counter.get(camera_name, -1) + 1
        rng_copy = copy.deepcopy(rng)
        img = render_fast(own, intruder, camera_name, rng=rng, **kw)
        rng_m = float(np.linalg.norm(np.asarray(intruder.pos_ned_m) - np.asarray(own.pos_ned_m)))
        if k % stride or not (min_range_m <= rng_m <= max_range_m):
            return img
        r.render_cfg = full_cfg
        try:
            ref = render_fast(own, intruder, camera_name, rng=rng_copy, **kw)
        finally:
            r.render_cfg = fast_cfg
        d = np.abs(img.astype(np.int16) - ref.astype(np.int16))
        m = mounts[camera_name]
        da, db = det.detect(img, own.t_s, m, own.euler_rad), det.detect(ref, own.t_s, m, own.euler_rad)
        rows.append({
            "camera": camera_name, "range_m": rng_m, "mean_abs_dn": float(d.mean()), "n_over_2dn": int((d > 2).sum()),
            "n_px": int(d.size), "max_dn": int(d.max()), "same_detections": same_detections(da, db), "n_det": len(db.detections),
        })
        return img

    keys0 = r.stats.sky_keys_drawn
    r.render_frame = compared  # the loop's frames: the fast ones; each compared with its full draw
    t0 = time.perf_counter()
    try:
        run_encounter(sc, sensor="rendered", avoid=True, context=ctx)
    finally:
        del r.render_frame
    wall = time.perf_counter() - t0
    return summarise(rows) | {"preset": preset, "wall_s": round(wall, 1), "sky_keys_drawn": r.stats.sky_keys_drawn - keys0}


def summarise(rows: list[dict]) -> dict:
    if not rows:
        return {"frames": 0}
    n_px = sum(x["n_px"] for x in rows)
    return {
        "frames": len(rows),
        "range_m": [round(min(x["range_m"] for x in rows), 1), round(max(x["range_m"] for x in rows), 1)],
        "cameras": sorted({x["camera"] for x in rows}),
        "mean_abs_dn": round(float(np.mean([x["mean_abs_dn"] for x in rows])), 4),
        "worst_frame_mean_abs_dn": round(max(x["mean_abs_dn"] for x in rows), 4),
        "frac_px_within_2dn": round(1.0 - sum(x["n_over_2dn"] for x in rows) / n_px, 6),
        "worst_frame_frac_px_within_2dn": round(1.0 - max(x["n_over_2dn"] / x["n_px"] for x in rows), 6),
        "max_abs_dn": max(x["max_dn"] for x in rows),
        "frac_frames_same_detections": round(float(np.mean([x["same_detections"] for x in rows])), 4),
        "frames_with_detections": int(sum(x["n_det"] > 0 for x in rows)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper_close")
    ap.add_argument("--presets", nargs="+", default=["clear", "broken_clouds"])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--stride", type=int, default=1, help="compare every n-th camera frame")
    ap.add_argument("--duration-s", type=float, default=None)
    ap.add_argument("--min-range-m", type=float, default=50.0)
    ap.add_argument("--max-range-m", type=float, default=900.0)
    args = ap.parse_args()
    from sim.scenario import load_scenario

    sc = load_scenario(args.scenario)
    if args.duration_s:
        sc = replace(sc, duration_s=args.duration_s)
    from sim.loop import EncounterContext

    ctx = EncounterContext()  # one renderer for the process (never let one go: sim/sensors/rendered.py)
    out = {"scenario": sc.name, "seed": args.seed, "load_average": [round(x, 2) for x in os.getloadavg()], "presets": {}}
    for p in args.presets:
        res = run_preset(ctx, sc, p, args.seed, max(1, args.stride), args.min_range_m, args.max_range_m)
        out["presets"][p] = res
        print(f"{p}: {json.dumps(res)}", file=sys.stderr)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
