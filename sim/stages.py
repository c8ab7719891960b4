"""Scenario sections of the estimator and decision stages, and the pluggable components.

``[estimator]`` is :class:`estimator.EstimatorConfig`, ``[size_ratio]`` is
:class:`estimator.SizeRatioConfig`; ``[decision]`` picks the threshold pair (theory.md
Table 7, pair no. 3 by default, the one flown with avoidance); ``[plugins]`` replaces a
stage by import path (``package.module:factory``) for software-in-the-loop testing.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

from estimator import EstimatorConfig, SizeRatioConfig, ThresholdPair

from .config import spec
from .scenario import register_section

__all__ = ["DecisionConfig", "PluginConfig", "load_plugin"]

register_section("estimator", EstimatorConfig)
register_section("size_ratio", SizeRatioConfig)


@dataclass(frozen=True)
class DecisionConfig:
    """``[decision]``: the threshold pair. ``table7_pair`` (1-5) takes a pair of theory.md
    Table 7; otherwise ``ttcpa_s`` with ``cpa_h`` or ``cpa_v`` (relative to R)."""

    table7_pair: int | None = spec(3, ge=1, le=5)
    ttcpa_s: float | None = spec(None, gt=0.0, le=60.0)
    cpa_h: float | None = spec(None, gt=0.0, le=1000.0)
    cpa_v: float | None = spec(None, gt=0.0, le=1000.0)
    zero_side: str = spec("right", choices=("left", "right"), doc="turn direction when beta_CPA is exactly 0")

    def validate(self) -> None:
        custom = self.ttcpa_s is not None or self.cpa_h is not None or self.cpa_v is not None
        if custom and self.ttcpa_s is None:
            raise ValueError("ttcpa_s: required with cpa_h or cpa_v")
        if custom and (self.cpa_h is None) == (self.cpa_v is None):
            raise ValueError("cpa_h: give exactly one of cpa_h and cpa_v with ttcpa_s")

    def pair(self) -> ThresholdPair:
        from estimator import TABLE7_PAIRS

        if self.ttcpa_s is not None:
            return ThresholdPair(ttcpa_s=self.ttcpa_s, cpa_h=self.cpa_h, cpa_v=self.cpa_v)
        return TABLE7_PAIRS[(self.table7_pair or 3) - 1]


register_section("decision", DecisionConfig)


@dataclass(frozen=True)
class PluginConfig:
    """``[plugins]``: import paths ``module:callable`` of replacement stages (docs/plugins.md).

    ``detector``: called as ``factory(scenario) -> obj`` with
    ``obj.detect(frame, t_s, camera_mount, euler_rad) -> FrameDetections``.
    ``estimator``: ``factory(scenario, beta_c_rad, focal_px) -> obj`` with
    ``obj.push(t_s, x_px, y_px, sx_px, sy_px) -> CpaEstimate | None`` and ``obj.reset()``.
    ``decision``: ``factory(scenario) -> obj`` with ``obj.update(est) -> Decision | None``.
    ``avoidance``: ``factory(scenario) -> callable(state, t_s, cfg, bank_limit_rad, decision,
    intruder_below) -> (state, AvoidCommand)`` (the signature of sim.avoidance.step_avoidance).
    """

    detector: str | None = spec(None)
    estimator: str | None = spec(None)
    decision: str | None = spec(None)
    avoidance: str | None = spec(None)

    def validate(self) -> None:
        for name in ("detector", "estimator", "decision", "avoidance"):
            path = getattr(self, name)
            if path is None:
                continue
            if ":" not in path:
                raise ValueError(f"{name}: expected 'package.module:callable', got {path!r}")
            try:
                load_plugin(path)
            except (ImportError, AttributeError) as exc:
                raise ValueError(f"{name}: cannot import {path!r}: {exc}") from None


register_section("plugins", PluginConfig)


def load_plugin(path: str):
    """The callable named by ``module:attr``."""
    mod_name, _, attr = path.partition(":")
    obj = importlib.import_module(mod_name)
    for part in attr.split("."):
        obj = getattr(obj, part)
    if not callable(obj):
        raise AttributeError(f"{path} is not callable")
    return obj
