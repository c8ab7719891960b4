"""The ``encsim`` command line. Heavy modules are imported inside each subcommand so that
``encsim --help`` and errors in arguments stay instant."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

__all__ = ["main"]

log = logging.getLogger("encsim")


class UserError(Exception):
    """An error caused by the user's input: printed as one line, no traceback."""


def _add_run(sub) -> None:
    p = sub.add_parser("run", help="fly one encounter (closed loop by default) and write its logs")
    p.add_argument("scenario", help="scenario file or shipped scenario name (e.g. paper_close)")
    p.add_argument("--seed", type=int, default=None, help="seed (default: the scenario's)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default: results/runs/<scenario>-seed<N>)")
    p.add_argument("--sensor", choices=("rendered", "analytic", "none"), default=None, help="sensor (default: the scenario's, rendered)")
    p.add_argument("--no-avoid", action="store_true", help="open loop: decisions are logged, no manoeuvre")
    p.add_argument("--video", type=Path, default=None, help="write both camera streams side by side to this mp4")
    p.add_argument("--record-frames", type=Path, default=None, metavar="DIR", help="save the raw camera frames (lossless PNG) for `encsim replay`")
    p.add_argument("--duration-s", type=float, default=None, help="override the scenario's duration")
    p.add_argument("--json", action="store_true", help="print the summary as JSON (no progress bar)")


def _cmd_run(args) -> int:
    from .scenario import load_scenario

    scenario = load_scenario(args.scenario)
    from .loop import run_encounter
    from .results import write_run_outputs

    if args.duration_s is not None:
        if not 0 < args.duration_s <= 3600:
            raise UserError(f"--duration-s: must be in (0, 3600], got {args.duration_s}")
        from dataclasses import replace

        scenario = replace(scenario, duration_s=args.duration_s)
    seed = scenario.seed if args.seed is None else args.seed
    if seed < 0:
        raise UserError(f"--seed: must be a non-negative integer, got {seed}")
    out = args.out or Path("results") / "runs" / f"{scenario.name}-seed{seed}"
    progress = None if args.json else _progress_bar(scenario.duration_s, f"{scenario.name} seed {seed}")
    try:
        result = run_encounter(
            scenario, seed=seed, sensor=args.sensor, avoid=not args.no_avoid, progress=progress, video_path=args.video,
            record_dir=args.record_frames,
        )
    finally:
        if progress is not None:
            progress.close()
    write_run_outputs(result, out)
    if args.json:
        print(json.dumps(result.summary, indent=2))
    else:
        _print_summary(result.summary, out)
    return 0


def _progress_bar(total_s: float, desc: str):
    from tqdm import tqdm

    return tqdm(total=round(total_s, 3), desc=desc, unit="sim s", bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} sim s [{elapsed}<{remaining}]", file=sys.stderr)


def _fmt(v, unit="", nd=1) -> str:
    return "-" if v is None else f"{v:.{nd}f}{unit}"


def _print_summary(s: dict, out: Path) -> None:
    cpa = s["true_cpa"]
    print(f"scenario        {s['scenario']} (seed {s['seed']}, sensor {s['sensor']}, avoidance {'on' if s['avoid'] else 'off'})")
    print(f"duration        {s['duration_s']:.1f} s simulated in {s['wall_s']:.1f} s ({s['realtime_factor']:.1f}x real time)")
    print(f"true CPA        {cpa['distance_m']:.2f} m at t = {cpa['t_s']:.2f} s (horizontal {cpa['horizontal_m']:.2f} m, vertical {cpa['vertical_m']:+.2f} m)")
    print(f"min separation  {s['min_separation_m']:.2f} m")
    fd = s.get("first_detection")
    if fd:
        print(f"first detection t = {fd['t_s']:.2f} s, range {fd['range_m']:.1f} m, true TTCPA {fd['ttcpa_true_s']:.2f} s ({fd['camera']} camera)")
    elif s["sensor"] != "none":
        print("first detection none")
    d = s.get("decision")
    if d:
        verdict = f"collision, avoid to the {d['side']}" if d["collision"] else "no collision"
        print(
            f"decision        t = {d['t_s']:.2f} s, {verdict}; est. TTCPA {_fmt(d['ttcpa_est_s'], ' s', 2)} (true {_fmt(d['ttcpa_true_s'], ' s', 2)}), "
            f"CPA_h {_fmt(d['cpa_h_est'], ' R', 1)}, range {d['range_m']:.1f} m"
        )
    elif s["sensor"] != "none":
        print("decision        none")
    if s.get("avoidance_start_t_s") is not None:
        print(f"avoidance       started at t = {s['avoidance_start_t_s']:.2f} s")
    print(f"status          {s['status']}")
    print(f"written to      {out}/")


def _add_render(sub) -> None:
    p = sub.add_parser("render", help="render one camera frame of a scenario to PNG")
    p.add_argument("scenario")
    p.add_argument("--t", type=float, default=0.0, dest="t_s", help="time in seconds (default 0)")
    p.add_argument("--camera", default="right", help="camera name (left or right)")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--out", type=Path, default=Path("frame.png"))
    p.add_argument("--flown", action="store_true", help="fly the encounter up to --t instead of placing the aircraft on their planned tracks")


def _cmd_render(args) -> int:
    from .scenario import load_scenario

    scenario = load_scenario(args.scenario)
    if not 0 <= args.t_s <= scenario.duration_s:
        raise UserError(f"--t: must be within [0, {scenario.duration_s}] s of {scenario.source}, got {args.t_s}")
    from .loop import render_scenario_frame_cli

    path = render_scenario_frame_cli(scenario, args.t_s, args.camera, args.out, seed=args.seed, flown=args.flown)
    print(f"wrote {path}")
    return 0


def _add_airframe(sub) -> None:
    p = sub.add_parser("airframe", help="trim an airframe and print its linear modes (beside published values)")
    p.add_argument("name", choices=("ultrastick", "sindy"))
    p.add_argument("--airspeed-mps", type=float, default=None)
    p.add_argument("--json", action="store_true")


def _cmd_airframe(args) -> int:
    from . import airframe

    kwargs = {} if args.airspeed_mps is None else {"airspeed_mps": args.airspeed_mps}
    report = airframe.airframe_report(args.name, **kwargs)
    if args.json:
        from .config import to_dict

        print(json.dumps(to_dict(report), indent=2, default=float))
    else:
        print(airframe.format_report(report))
    return 0


def _add_campaign(sub) -> None:
    p = sub.add_parser("campaign", help="run a Monte-Carlo campaign on Ray (resumable)")
    p.add_argument("campaign", help="campaign TOML file or shipped campaign name (e.g. smoke)")
    p.add_argument("--workers", type=int, default=None, help="Ray workers (default: CPU count)")
    p.add_argument("--address", default=None, help="join an existing Ray cluster at this address")
    p.add_argument("--out", type=Path, default=Path("results"), help="results root (default results/)")
    p.add_argument("--serial", action="store_true", help="run in this process without Ray (debugging)")
    p.add_argument("--runs", type=int, default=None, help="override the number of runs")
    p.add_argument("--sensor", choices=("rendered", "analytic", "none"), default=None, help="override the campaign's sensor")


def _cmd_campaign(args) -> int:
    from .campaign import run_campaign_cli

    return run_campaign_cli(args)


def _add_tune(sub) -> None:
    from .tune import add_tune_arguments

    p = sub.add_parser("tune", help="sweep decision thresholds over a campaign's frames (offline)")
    add_tune_arguments(p)


def _cmd_tune(args) -> int:
    from .tune import run_tune

    return run_tune(args)


def _add_report(sub) -> None:
    from .report import add_report_arguments

    p = sub.add_parser("report", help="write an HTML report of a campaign")
    add_report_arguments(p)


def _cmd_report(args) -> int:
    from .report import run_report

    return run_report(args)


def _add_scenarios(sub) -> None:
    p = sub.add_parser("scenarios", help="list the shipped scenarios and campaigns")
    p.add_argument("--check", nargs="*", metavar="FILE", help="validate these scenario files and exit")


def _cmd_scenarios(args) -> int:
    from .scenario import SCENARIO_DIR, load_scenario

    if args.check:
        for f in args.check:
            s = load_scenario(f)
            print(f"{f}: ok ({s.name})")
        return 0
    for path in sorted(SCENARIO_DIR.glob("*.toml")):
        s = load_scenario(path)
        print(f"{s.name:20s} {s.description}")
    camp = SCENARIO_DIR / "campaigns"
    if camp.is_dir():
        print("campaigns:")
        for path in sorted(camp.glob("*.toml")):
            print(f"  {path.stem}")
    return 0


def _add_calibrate(sub) -> None:
    from .calibrate import add_calibrate_arguments

    add_calibrate_arguments(sub.add_parser("calibrate", help="fit the analytic sensor's model to rendered runs"))


def _cmd_calibrate(args) -> int:
    from .calibrate import run_calibrate

    return run_calibrate(args)


def _add_replay(sub) -> None:
    from .replay import add_replay_arguments

    add_replay_arguments(sub.add_parser("replay", help="run recorded frames and states through a detector and estimator offline"))


def _cmd_replay(args) -> int:
    from .replay import run_replay

    return run_replay(args)


def _add_import_log(sub) -> None:
    from .flightlog import add_import_arguments

    add_import_arguments(sub.add_parser("import-log", help="import a flight log (CSV) into the estimator, truth and tuning tables"))


def _cmd_import_log(args) -> int:
    from .flightlog import run_import

    return run_import(args)


_OPTIONAL = {
    # Subcommands whose parsers import their module (for shared argument definitions).
    "tune": (_add_tune, _cmd_tune),
    "report": (_add_report, _cmd_report),
    "calibrate": (_add_calibrate, _cmd_calibrate),
    "replay": (_add_replay, _cmd_replay),
    "import-log": (_add_import_log, _cmd_import_log),
}

_COMMANDS = {
    "run": (_add_run, _cmd_run),
    "render": (_add_render, _cmd_render),
    "airframe": (_add_airframe, _cmd_airframe),
    "campaign": (_add_campaign, _cmd_campaign),
    "scenarios": (_add_scenarios, _cmd_scenarios),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="encsim", description="Closed-loop encounter simulator for vision-based sense and avoid.")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv for debug)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, (add, _) in {**_COMMANDS, **_OPTIONAL}.items():
        try:
            add(sub)
        except ImportError as exc:  # a stage whose module is not installed
            log.debug("subcommand %s unavailable: %s", name, exc)
    return parser


def main(argv: list[str] | None = None) -> int:
    from .config import ConfigError

    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=[logging.WARNING, logging.INFO, logging.DEBUG][min(args.verbose, 2)], format="%(levelname)s %(name)s: %(message)s")
    handler = {**_COMMANDS, **_OPTIONAL}[args.command][1]
    try:
        return handler(args) or 0
    except (ConfigError, UserError) as exc:
        print(f"encsim {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"encsim {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
