"""Full-encounter benchmark: wall time and real-time factor of paper_close, closed loop with
avoidance, for the rendered and the analytic sensor and flight only; where the time goes
(render stages: background = the draw, or the fast path's ground draw and sky composite with
its sky keys; intruder patch; optics; sensor).

    python bench/bench_encounter.py [--duration-s 40] [--full-render] [--overlap] [--no-threads]

``--full-render`` also runs the rendered loop with ``[render] fast_path = false`` (every frame
drawn in full); ``--overlap`` also runs it with ``[render] overlap_cameras = true`` (a camera's
chain and detection in a second thread while the next camera is drawn; the default draws,
finishes and detects each camera before the next). With the overlap the stages' times are each
thread's own and may add up to more than the wall time: the time split then gives
``overlapped_s`` (stages minus wall, > 0) instead of ``flight_and_loop``.
Prints one JSON object on its last line.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration-s", type=float, default=40.0)
    ap.add_argument("--skip-rendered", action="store_true")
    ap.add_argument("--full-render", action="store_true", help="also the rendered loop without the fast path")
    ap.add_argument("--overlap", action="store_true", help="also the rendered loop with the cameras overlapped")
    ap.add_argument("--no-threads", action="store_true", help="also the rendered loop without the sky-fill thread")
    args = ap.parse_args()
    import os

    from sim.loop import EncounterContext, run_encounter
    from sim.perception import scenario_renderer
    from sim.scenario import load_scenario

    base = replace(load_scenario("paper_close"), duration_s=args.duration_s)
    out: dict = {"scenario": "paper_close", "sim_s": args.duration_s, "load_average": [round(x, 2) for x in os.getloadavg()]}
    runs = [("none", "none", {}), ("analytic", "analytic", {})]
    if not args.skip_rendered:
        runs.append(("rendered", "rendered", {}))
        if args.no_threads:
            runs.append(("rendered_no_threads", "rendered", {"sky_fill_thread": False}))
        if args.overlap:
            runs.append(("rendered_overlapped", "rendered", {"overlap_cameras": True}))
        if args.full_render:
            runs.append(("rendered_full", "rendered", {"fast_path": False}))
    ctx = EncounterContext()
    for label, sensor, render in runs:
        overlap = render.get("overlap_cameras", False)
        s = replace(base, sections={**base.sections, "render": replace(base.render, **render)})
        renderer = None
        if sensor == "rendered":
            renderer = scenario_renderer(s, ctx)  # context creation is a one-off per worker process
            before = dict(renderer.timing_s)
            keys_before = renderer.stats.sky_keys_drawn
        t0 = time.perf_counter()
        c0 = time.process_time()
        r = run_encounter(s, sensor=sensor, avoid=True, context=ctx)
        wall = time.perf_counter() - t0
        out[f"{label}_wall_s"] = round(wall, 3)
        out[f"{label}_cpu_s"] = round(time.process_time() - c0, 3)
        out[f"{label}_realtime_factor"] = round(args.duration_s / wall, 2)
        if "timing_s" in r.summary:
            t = dict(r.summary["timing_s"])
            rest = wall - sum(t.values())
            if rest >= 0.0 or not overlap:
                t["flight_and_loop"] = round(rest, 3)
            else:
                t["overlapped_s"] = round(-rest, 3)
            out[f"{label}_time_split_s"] = t
        if renderer is not None:
            out[f"{label}_render_stages_s"] = {k: round(v - before.get(k, 0.0), 3) for k, v in renderer.timing_s.items()}
            out[f"{label}_sky_keys_drawn"] = renderer.stats.sky_keys_drawn - keys_before
        print(f"{label:13s} {wall:7.2f} s wall, {args.duration_s / wall:7.1f}x real time", file=sys.stderr)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
