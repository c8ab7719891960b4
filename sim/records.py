"""The typed records the stages produce and every results reader and writer.

- :class:`FrameRecord`: one row of the per-frame log (``frames.parquet``), one per processed
  camera per camera tick: what the sensor saw, the tracked measurement, the estimate, the truth.
  ``FRAME_COLUMNS`` (its field names) is the schema.
- :func:`run_row`: one row of a campaign's ``runs.parquet`` from an encounter summary;
  :func:`runs_table`, :func:`tag_frames`, :func:`frames_table`: the campaign tables;
  :func:`write_run_outputs`: one encounter's folder; :func:`atomic_parquet`, :func:`json_default`.
"""


from __future__ import annotations

import json
import math
import operator
import os
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from sim.core.frozen import with_make

__all__ = [
    "FrameRecord",
    "FRAME_COLUMNS",
    "frame_table",
    "write_run_outputs",
    "json_default",
    "atomic_parquet",
    "run_row",
    "tag_frames",
    "runs_table",
    "frames_table",
    "ResultsInputError",
    "read_checked_parquet",
    "column_as_numpy",
    "read_manifest",
    "prepare_output_dir",
    "check_output_file",
]


def json_default(o):
    """``json.dumps`` default for numpy scalars and arrays."""
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


@with_make
@dataclass(frozen=True)
class FrameRecord:
    """One row of the per-frame log: one processed camera at one camera tick.

    Distances relative to the intruder's span R unless the name says metres; image
    coordinates in pixels relative to the principal point (x right, y down); ``cpa_v`` signed
    (Y down: positive = intruder below). None = not applicable in this frame (no tracked
    measurement, no estimate, no detection near the true box, box not visible).
    """

    t_s: float
    camera: str
    detected: bool  # the camera's frame has at least one detection
    n_detections: int
    tracked: bool  # the confirmed track was measured in this camera
    # The tracked measurement (as detected) and after egomotion compensation.
    meas_x_px: float | None = None
    meas_y_px: float | None = None
    meas_sx_px: float | None = None
    meas_sy_px: float | None = None
    comp_x_px: float | None = None
    comp_y_px: float | None = None
    comp_sx_px: float | None = None
    comp_sy_px: float | None = None
    # The camera's estimate (estimator output) from its window.
    ttcpa_est_s: float | None = None
    cpa_h_est: float | None = None
    cpa_v_est: float | None = None
    cpa_v_h_est: float | None = None
    beta_cpa_est_rad: float | None = None
    k_est: float | None = None
    crossing: bool | None = None
    # Straight-line truth at this instant (sim/truth.py).
    ttcpa_true_s: float | None = None
    cpa_h_true: float | None = None
    cpa_v_true: float | None = None
    cpa_v_h_true: float | None = None
    beta_cpa_true_rad: float | None = None
    k_true: float | None = None
    range_m: float | None = None
    # The intruder's exact image in this camera.
    true_visible: bool | None = None
    true_x_px: float | None = None
    true_y_px: float | None = None
    true_sx_px: float | None = None
    true_sy_px: float | None = None
    true_above_horizon_px: float | None = None
    # How the intruder looks (sim/sensors/appearance.py): clear-sky Weber contrast, and the
    # elevation of the line of sight above its wing plane (deg); covariates of the calibration.
    true_contrast: float | None = None
    true_view_elev_deg: float | None = None
    # The camera's detection nearest the true box, tracked or not (calibration).
    det_x_px: float | None = None
    det_y_px: float | None = None
    det_sx_px: float | None = None
    det_sy_px: float | None = None
    det_contrast: float | None = None
    # The largest other detection of the camera (clutter: its position and size; calibration).
    other_det_x_px: float | None = None
    other_det_y_px: float | None = None
    other_det_sx_px: float | None = None
    other_det_sy_px: float | None = None
    # The closed loop around it.
    decision_state: str | None = None  # "pending" | "decided"
    decision_input: bool | None = None  # this row's estimate was the one handed to the decision rule
    avoid_phase: str | None = None
    own_phi_rad: float | None = None
    own_theta_rad: float | None = None
    own_psi_rad: float | None = None
    bank_cmd_rad: float | None = None


#: Columns of the per-frame log, in order (the fields of :class:`FrameRecord`).
FRAME_COLUMNS = [f.name for f in fields(FrameRecord)]
_FRAME_FIELDS = operator.attrgetter(*FRAME_COLUMNS)


def frame_table(records):
    """The per-frame log of one encounter as a pyarrow Table with ``FRAME_COLUMNS``."""
    import pyarrow as pa

    if not records:
        return pa.table({c: pa.array([], pa.float64()) for c in FRAME_COLUMNS})
    # Each record's fields in one C call, transposed into the columns (the same lists as a
    # getattr per field per record, at a fraction of the cost).
    columns = zip(*map(_FRAME_FIELDS, records))
    return pa.table({c: list(col) for c, col in zip(FRAME_COLUMNS, columns)})


def finite_or_nan(v) -> float:
    """``float(v)``, NaN for None."""
    return float(v) if v is not None else float("nan")


def finite_or_none(v) -> float | None:
    """``float(v)``, None for None or a non-finite value (JSON summaries)."""
    return None if v is None or not math.isfinite(v) else float(v)


def prepare_output_dir(path: Path, option: str) -> Path:
    """Create the output folder ``path`` (given by ``option``) and check that files can be
    written in it, before any work starts; a :class:`UserError` naming the option otherwise
    (a file in the way, no permission, a full or read-only disk)."""
    import tempfile

    from sim.core.errors import UserError

    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UserError(f"{option} {path}: exists and is not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".write-test-"):
            pass
    except OSError as exc:
        raise UserError(f"{option} {path}: cannot write there: {exc.strerror or exc}") from None
    return path


def check_output_file(path: Path, option: str, suffixes: tuple[str, ...]) -> Path:
    """Check an output file's name and folder before any work starts (:func:`prepare_output_dir`)."""
    from sim.core.errors import UserError

    path = Path(path)
    if path.suffix.lower() not in suffixes:
        raise UserError(f"{option} {path}: expected a {' or '.join(suffixes)} file, got {path.suffix or 'no suffix'!r}")
    if path.is_dir():
        raise UserError(f"{option} {path}: is a folder, expected a file")
    prepare_output_dir(path.parent if str(path.parent) else Path("."), option)
    return path


def write_run_outputs(result, out_dir: Path) -> Path:
    """Write ``trajectories.parquet``, ``frames.parquet`` (with a sensor) and
    ``summary.json`` into ``out_dir`` (created). Files appear atomically."""
    import pyarrow.parquet as pq

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)

    def write_table(table, name):
        tmp = out / f".{name}.tmp"
        pq.write_table(table, tmp)
        os.replace(tmp, out / name)

    write_table(result.trajectories, "trajectories.parquet")
    if result.frames is not None:
        write_table(result.frames, "frames.parquet")
    tmp = out / ".summary.json.tmp"
    tmp.write_text(json.dumps(result.summary, indent=2, default=json_default) + "\n")
    os.replace(tmp, out / "summary.json")
    return out


# ----------------------------------------------------------------------------- campaign tables


def _flatten(prefix: str, value: Any, out: dict) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(f"{prefix}_{k}" if prefix else k, v, out)
    else:
        out[prefix] = value


def run_row(spec, summary: dict | None, status: str, attempts: int) -> dict:
    """One row of runs.parquet from an encounter's summary (``spec``: the run's
    sim.scenario.campaign.RunSpec, or any object with its run_id, seed, avoid, sensor, params and
    scenario).

    Only deterministic outcome fields are copied: wall-clock figures (``wall_s``,
    ``realtime_factor``) would make two identical campaigns differ, so they go to timing.json.
    """
    row: dict[str, Any] = {"run_id": spec.run_id, "seed": spec.seed, "avoid": spec.avoid, "status": status, "attempts": attempts,
                           "sensor": spec.sensor or spec.scenario.sensor.kind}
    for k, v in spec.params.items():
        row[f"p_{k}"] = v
    if summary:
        flat: dict[str, Any] = {}
        for key in ("sensor", "duration_s", "min_separation_m", "terminated", "truncated"):
            if key in summary:
                flat[key] = summary[key]
        _flatten("true_cpa", summary.get("true_cpa") or {}, flat)
        fd = summary.get("first_detection") or {}
        for k in ("t_s", "range_m", "ttcpa_true_s", "camera"):
            flat[f"first_detection_{k}"] = fd.get(k)
        dec = summary.get("decision") or {}
        for k in ("t_s", "range_m", "ttcpa_true_s", "ttcpa_est_s", "cpa_h_est", "cpa_v_est", "collision", "side", "rule", "pair"):
            flat[f"decision_{k}"] = dec.get(k)
        flat["avoidance_start_t_s"] = summary.get("avoidance_start_t_s")
        row.update(flat)
    return row


def tag_frames(frames, run_id: int, avoid: bool, sensor: str):
    """An encounter's frame table with the columns that tell it apart in a results folder."""
    import pyarrow as pa

    n = frames.num_rows
    frames = frames.append_column("run_id", pa.array([run_id] * n, pa.int64()))
    frames = frames.append_column("avoid", pa.array([avoid] * n, pa.bool_()))
    return frames.append_column("sensor", pa.array([sensor] * n, pa.string()))


def runs_table(rows: list[dict]):
    """runs.parquet from run rows (:func:`run_row`): sorted by run, avoid mode and sensor;
    columns bookkeeping first, then parameters, then outcomes."""
    import pyarrow as pa

    rows = sorted(rows, key=lambda r: (r["run_id"], r["avoid"], str(r.get("sensor"))))
    columns: list[str] = []
    for r in rows:
        columns.extend(k for k in r if k not in columns)
    head = ["run_id", "seed", "avoid", "status", "attempts"]
    params = sorted(c for c in columns if c.startswith("p_"))
    rest = sorted(c for c in columns if c not in head and not c.startswith("p_"))
    data = {c: [r.get(c) for r in rows] for c in head + params + rest if any(c in r for r in rows)}
    return pa.table({c: _column(v) for c, v in data.items()})


def frames_table(tables: list):
    """frames.parquet from tagged frame tables (:func:`tag_frames`): sorted by run, sensor,
    avoid mode and time, those columns first."""
    import pyarrow as pa

    ft = pa.concat_tables(tables, promote_options="default")
    keys = [ft.column("t_s").to_numpy(), ft.column("avoid").to_numpy()]
    if "sensor" in ft.column_names:
        keys.append(np.asarray(ft.column("sensor").to_pylist(), dtype=object).astype(str))
    ft = ft.take(pa.array(np.lexsort(tuple(keys) + (ft.column("run_id").to_numpy(),))))
    lead = ["run_id", "avoid"] + (["sensor"] if "sensor" in ft.column_names else []) + ["t_s"]
    return ft.select(lead + [c for c in ft.column_names if c not in lead])


def _column(values: list):
    import pyarrow as pa

    non_null = [v for v in values if v is not None]
    if non_null and all(isinstance(v, bool) for v in non_null):
        return pa.array(values, pa.bool_())
    if non_null and all(isinstance(v, int) and not isinstance(v, bool) for v in non_null):
        return pa.array(values, pa.int64())
    if non_null and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in non_null):
        return pa.array([None if v is None else float(v) for v in values], pa.float64())
    return pa.array([None if v is None else str(v) for v in values], pa.string())


def atomic_parquet(table, path: Path) -> None:
    import pyarrow.parquet as pq

    tmp = path.with_name(f".{path.name}.tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)


# ----------------------------------------------------------------------------- reading results folders


class ResultsInputError(ValueError):
    """A results folder (campaign, replay, import) is unusable; the message names the file
    and what is wrong."""


def read_checked_parquet(path: Path, required: Sequence[str], optional: Sequence[str] = ()):
    """Read the ``required`` columns (and those of ``optional`` that exist) of a Parquet file
    as a pyarrow Table; ResultsInputError naming the file if it or a required column is missing."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    if not path.is_file():
        raise ResultsInputError(f"{path}: file not found")
    try:
        schema = pq.read_schema(path)
    except (pa.ArrowException, OSError) as exc:
        raise ResultsInputError(f"{path}: cannot read as Parquet ({exc})") from None
    names = set(schema.names)
    missing = [c for c in required if c not in names]
    if missing:
        raise ResultsInputError(f"{path}: missing column(s) {', '.join(missing)} (has: {', '.join(schema.names)})")
    wanted = list(required) + [c for c in optional if c in names and c not in required]
    try:
        table = pq.read_table(path, columns=wanted)
    except (pa.ArrowException, OSError) as exc:
        raise ResultsInputError(f"{path}: cannot read as Parquet ({exc})") from None
    return table


def column_as_numpy(table, name: str, path: Path, kind: str) -> np.ndarray:
    """A column as numpy: kind "int" (no nulls), "bool" (no nulls), "float" (nulls -> NaN), "str"."""
    import pyarrow as pa
    import pyarrow.compute as pc

    col = table.column(name)
    t = col.type
    if kind == "str":
        if not (pa.types.is_string(t) or pa.types.is_large_string(t) or pa.types.is_dictionary(t)):
            raise ResultsInputError(f"{path}: column {name} must hold strings, has type {t}")
        return np.asarray(col.cast(pa.string()).to_pylist(), dtype=object)
    if kind == "bool":
        if not pa.types.is_boolean(t):
            raise ResultsInputError(f"{path}: column {name} must be boolean, has type {t}")
        if col.null_count:
            raise ResultsInputError(f"{path}: column {name} has {col.null_count} null value(s)")
        return col.to_numpy(zero_copy_only=False).astype(bool)
    if kind == "int":
        if not pa.types.is_integer(t):
            raise ResultsInputError(f"{path}: column {name} must be integer, has type {t}")
        if col.null_count:
            raise ResultsInputError(f"{path}: column {name} has {col.null_count} null value(s)")
        return col.to_numpy(zero_copy_only=False).astype(np.int64)
    if not (pa.types.is_floating(t) or pa.types.is_integer(t) or pa.types.is_null(t)):
        raise ResultsInputError(f"{path}: column {name} must be numeric, has type {t}")
    if pa.types.is_null(t):
        return np.full(len(col), np.nan)
    return pc.cast(col, pa.float64()).to_numpy(zero_copy_only=False)


def read_manifest(result_dir: Path) -> dict:
    """result_dir/manifest.json as a dict; ResultsInputError naming the file if absent or invalid."""
    path = result_dir / "manifest.json"
    if not path.is_file():
        raise ResultsInputError(f"{path}: file not found")
    try:
        manifest = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ResultsInputError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(manifest, dict):
        raise ResultsInputError(f"{path}: must hold a JSON object, got {type(manifest).__name__}")
    return manifest
