"""JSBSim aircraft models (data) and their airframe limits.

``AIRCRAFT_DIR/<name>/<name>.xml`` is the JSBSim model, ``<name>/Engines/`` its motor and
propeller files, and ``<name>/<name>.toml`` the airframe limits and autopilot gains.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["AIRCRAFT_DIR", "AirframeLimits", "airframe_limits", "airframe_table", "known_airframes"]

#: Folder holding one sub-folder per model. Its parent is the JSBSim root directory.
AIRCRAFT_DIR = Path(__file__).resolve().parent


@dataclass(frozen=True)
class AirframeLimits:
    """Limits of one airframe (the ``[limits]`` table of ``<name>.toml``)."""

    name: str
    bank_limit_deg: float
    stall_speed_mps: float
    alpha_stall_deg: float
    cruise_airspeed_mps: float
    surface_limit_deg: float
    surface_rate_limit_dps: float
    engines: int


def known_airframes() -> tuple[str, ...]:
    """Names of the shipped models."""
    return tuple(sorted(p.parent.name for p in AIRCRAFT_DIR.glob("*/*.xml") if p.stem == p.parent.name))


def airframe_table(name: str, table: str) -> dict[str, Any]:
    """A table of ``aircraft/<name>/<name>.toml`` (empty when absent)."""
    path = AIRCRAFT_DIR / name / f"{name}.toml"
    if not path.exists():
        raise ValueError(f"unknown airframe {name!r} (known: {', '.join(known_airframes())})")
    with open(path, "rb") as fh:
        data = tomllib.load(fh)
    return dict(data.get(table, {}))


def airframe_limits(name: str) -> AirframeLimits:
    """Airframe limits (bank limit, stall speed, ...) of a shipped model."""
    t = airframe_table(name, "limits")
    return AirframeLimits(
        name=name,
        bank_limit_deg=float(t["bank_limit_deg"]),
        stall_speed_mps=float(t["stall_speed_mps"]),
        alpha_stall_deg=float(t["alpha_stall_deg"]),
        cruise_airspeed_mps=float(t["cruise_airspeed_mps"]),
        surface_limit_deg=float(t["surface_limit_deg"]),
        surface_rate_limit_dps=float(t["surface_rate_limit_dps"]),
        engines=int(t["engines"]),
    )
