"""Benchmark of the vectorised estimator, plus the accuracy tables of docs/estimator.md.

    python bench/bench_estimator.py                 # timing only
    python bench/bench_estimator.py --accuracy      # also the accuracy tables (markdown)

The last line printed is one JSON object with the figures.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from estimator import EstimatorConfig, estimate, estimate_batch  # noqa: E402
from estimator.oracle import disc_image_parameters, straight_line_positions, straight_line_truth  # noqa: E402

R_M, F_PX, DT_S = 1.27, 997.3, 1.0 / 7.5
CAMERAS_RAD = np.radians([-30.0, 0.0, 30.0])


def make_windows(rng: np.random.Generator, n: int, w: int, d_m, theta_deg=None, vertical: str = "mixed"):
    """n random straight-line windows ending at range ``d_m`` (scalar or (n,)) in view."""
    cam = rng.choice(CAMERAS_RAD, n)
    th = np.radians(rng.uniform(-30, 30, n) if theta_deg is None else np.broadcast_to(theta_deg, (n,)) * rng.choice([-1, 1], n))
    az = cam + th
    d = np.broadcast_to(np.asarray(d_m, float), (n,))
    el = np.radians(rng.uniform(-10, 10, n))
    p = np.stack([d * np.cos(el) * np.sin(az), d * np.sin(el), d * np.cos(el) * np.cos(az)], axis=1)
    heading = np.radians(180.0 + rng.uniform(-60, 60, n))
    v = np.stack([17 * np.sin(heading), np.zeros(n), 17 * np.cos(heading) - 20.0], axis=1)
    if vertical == "mixed":
        # Half cross the own plane within +-20 s; half are level.
        crossing = rng.random(n) < 0.5
        tcy = rng.uniform(2, 20, n) * rng.choice([-1, 1], n)
        v[:, 1] = np.where(crossing, -p[:, 1] / tcy, 0.0)
    t = np.broadcast_to(1000.0 + DT_S * (np.arange(w) - (w - 1)), (n, w))
    pos = straight_line_positions(p, v, np.full(n, t[0, -1]), t)
    img = disc_image_parameters(pos, R_M, cam[:, None], F_PX)
    return t, img, cam, p, v, pos


def bench(n: int, w: int, repeats: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    t, img, cam, *_ = make_windows(rng, n, w, rng.uniform(60, 400, n))
    cfg = EstimatorConfig(window_frames=w)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        estimate_batch(t, img.x_px, img.y_px, img.sx_px, img.sy_px, cam, F_PX, cfg)
        times.append(time.perf_counter() - t0)
    n_single = 2000
    t0 = time.perf_counter()
    for i in range(n_single):
        estimate(t[i], img.x_px[i], img.y_px[i], img.sx_px[i], img.sy_px[i], float(cam[i]), F_PX, cfg)
    single_s = (time.perf_counter() - t0) / n_single
    best = min(times)
    return {
        "windows_per_s": n / best,
        "windows_per_s_median": n / float(np.median(times)),
        "window_frames": w,
        "n_windows": n,
        "repeats": repeats,
        "best_batch_s": best,
        "single_estimate_us": single_s * 1e6,
        "seed": seed,
    }


def _errors(t, img, cam, p, v, pos, step_px=None):
    if step_px is not None:
        q = lambda a: np.round(a / step_px) * step_px  # noqa: E731
        x, y, sx, sy = q(img.x_px), q(img.y_px), q(img.sx_px), q(img.sy_px)
        sx, sy = np.maximum(sx, step_px), np.maximum(sy, step_px)
    else:
        x, y, sx, sy = img.x_px, img.y_px, img.sx_px, img.sy_px
    b = estimate_batch(t, x, y, sx, sy, cam, F_PX)
    tr = straight_line_truth(p, v, t[0, -1], R_M)
    d_r = np.min(np.linalg.norm(pos, axis=2), axis=1) / R_M
    dbeta = np.abs(np.angle(np.exp(1j * (b.beta_cpa_rad - tr.beta_cpa_rad))))
    return {
        "ttcpa": np.abs(b.ttcpa_s - tr.ttcpa_s) * np.linalg.norm(v, axis=1) / (d_r * R_M),
        "ttcpa_rel": np.abs(b.ttcpa_s - tr.ttcpa_s) / np.abs(tr.ttcpa_s),
        "cpa_h": np.abs(b.cpa_h - tr.cpa_h) / d_r,
        "cpa_v": np.abs(b.cpa_v - tr.cpa_v) / d_r,
        "beta": dbeta * tr.cpa_h / d_r,
        "crossing_ok": b.crossing == (v[:, 1] != 0),
    }


def accuracy(seed: int, n: int = 4000, w: int = 7) -> dict:
    """Max normalised errors on ideal data vs range and view angle, and median errors with
    quantisation vs range."""
    rng = np.random.default_rng(seed)
    ideal = {}
    for d in (50.0, 100.0, 200.0, 400.0):
        for th in (0.0, 15.0, 30.0):
            e = _errors(*make_windows(rng, n, w, d, th))
            ok = e["crossing_ok"]
            ideal[f"{d:.0f}m_{th:.0f}deg"] = {k: float(np.nanmax(e[k][ok])) for k in ("ttcpa", "cpa_h", "cpa_v", "beta")}
    quant = {}
    for step in (0.5, 1.0):
        for d in (50.0, 100.0, 150.0, 200.0):
            e = _errors(*make_windows(rng, n, w, d, vertical="level"), step_px=step)
            quant[f"{step}px_{d:.0f}m"] = {
                "ttcpa_rel_median": float(np.nanmedian(e["ttcpa_rel"])),
                "ttcpa_rel_p90": float(np.nanpercentile(e["ttcpa_rel"], 90)),
                "cpa_h_median": float(np.nanmedian(e["cpa_h"])),
                "cpa_v_median": float(np.nanmedian(e["cpa_v"])),
                "crossing_false_alarm": float(1.0 - np.mean(e["crossing_ok"])),
            }
    return {"ideal_max": ideal, "quantised": quant}


def _print_tables(acc: dict) -> None:
    print("| range | view angle | TTCPA | CPA_h | CPA_v | beta |")
    print("|---|---|---|---|---|---|")
    for key, e in acc["ideal_max"].items():
        d, th = key.split("_")
        print(f"| {d} | {th} | {e['ttcpa']:.1e} | {e['cpa_h']:.1e} | {e['cpa_v']:.1e} | {e['beta']:.1e} |")
    print()
    print("| step | range | TTCPA rel. median | TTCPA rel. p90 | CPA_h/d median | CPA_v/d median | false crossings |")
    print("|---|---|---|---|---|---|---|")
    for key, e in acc["quantised"].items():
        step, d = key.split("_")
        print(
            f"| {step} | {d} | {e['ttcpa_rel_median']:.3f} | {e['ttcpa_rel_p90']:.3f} | {e['cpa_h_median']:.1e} | "
            f"{e['cpa_v_median']:.1e} | {e['crossing_false_alarm']:.2f} |"
        )


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-windows", type=int, default=200_000)
    ap.add_argument("--window-frames", type=int, default=7)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=20240601)
    ap.add_argument("--accuracy", action="store_true", help="also compute and print the accuracy tables")
    args = ap.parse_args(argv)
    out = bench(args.n_windows, args.window_frames, args.repeats, args.seed)
    if args.accuracy:
        acc = accuracy(args.seed)
        _print_tables(acc)
        out["accuracy"] = acc
        out["ideal_max_error_beyond_50m"] = max(max(e.values()) for e in acc["ideal_max"].values())
    print(json.dumps(out))


if __name__ == "__main__":
    main()
