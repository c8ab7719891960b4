"""JSBSim aircraft models (data) and their airframe limits.

``AIRCRAFT_DIR/<name>/<name>.xml`` is the JSBSim model, ``<name>/Engines/`` its motor and
propeller files, ``<name>/<name>.toml`` the airframe limits and autopilot gains, and
``<name>/envelope.toml`` the airspeed envelope measured by a trim sweep of the model
(written by ``encsim airframe NAME --envelope --write``, sim/flight/airframe.py).
"""

from __future__ import annotations

import functools
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["AIRCRAFT_DIR", "AirframeLimits", "AirspeedEnvelope", "airframe_limits", "airframe_envelope", "airframe_table", "known_airframes", "isa_density_kgpm3"]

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


@functools.lru_cache(maxsize=None)
def _airframe_file(name: str) -> dict[str, Any]:
    """``aircraft/<name>/<name>.toml`` parsed, once per process (shipped data: every flight of
    an encounter reads its limits and gains)."""
    path = AIRCRAFT_DIR / name / f"{name}.toml"
    if not path.exists():
        raise ValueError(f"unknown airframe {name!r} (known: {', '.join(known_airframes())})")
    with open(path, "rb") as fh:
        return tomllib.load(fh)


def airframe_table(name: str, table: str) -> dict[str, Any]:
    """A table of ``aircraft/<name>/<name>.toml`` (empty when absent); a fresh dict."""
    return dict(_airframe_file(name).get(table, {}))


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


@dataclass(frozen=True)
class AirspeedEnvelope:
    """True airspeeds (m/s) at which the JSBSim model trims in straight and level flight at
    ``height_asl_m`` (ISA), from ``<name>/envelope.toml``.

    :meth:`contains` scales a true airspeed flown at another altitude to the envelope's
    density by equal dynamic pressure (equivalent airspeed): both ends are set by dynamic
    pressure (the lift limit below, the power-limited drag above, to first order).
    """

    name: str
    min_airspeed_mps: float
    max_airspeed_mps: float
    height_asl_m: float
    step_mps: float

    def equivalent_mps(self, airspeed_mps: float, height_asl_m: float) -> float:
        """A true airspeed at ``height_asl_m`` as the true airspeed of equal dynamic pressure
        at the envelope's altitude."""
        return airspeed_mps * (isa_density_kgpm3(height_asl_m) / isa_density_kgpm3(self.height_asl_m)) ** 0.5

    def contains(self, airspeed_mps: float, height_asl_m: float | None = None) -> bool:
        v = airspeed_mps if height_asl_m is None else self.equivalent_mps(airspeed_mps, height_asl_m)
        return self.min_airspeed_mps - 1e-9 <= v <= self.max_airspeed_mps + 1e-9

    def describe(self) -> str:
        return (f"{self.min_airspeed_mps:g}-{self.max_airspeed_mps:g} m/s at {self.height_asl_m:g} m ASL "
                f"(aircraft/{self.name}/envelope.toml)")


def isa_density_kgpm3(height_asl_m: float) -> float:
    """ISA troposphere density (kg/m^3): 1.225 (1 - 2.25577e-5 h)^4.2559 (h in m, < 11 km)."""
    return 1.225 * (1.0 - 2.25577e-5 * float(height_asl_m)) ** 4.2559


def airframe_envelope(name: str) -> AirspeedEnvelope:
    """The stored trim-sweep airspeed envelope of a shipped model."""
    airframe_table(name, "limits")  # a clear error for an unknown name
    path = AIRCRAFT_DIR / name / "envelope.toml"
    if not path.exists():
        raise ValueError(f"aircraft/{name}/envelope.toml: missing (write it with `encsim airframe {name} --envelope --write`)")
    with open(path, "rb") as fh:
        t = tomllib.load(fh)["envelope"]
    return AirspeedEnvelope(name, float(t["min_airspeed_mps"]), float(t["max_airspeed_mps"]), float(t["height_asl_m"]), float(t["step_mps"]))
