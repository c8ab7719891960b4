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
    confirm_frames: int = spec(
        3, ge=1, le=20,
        doc="consecutive estimates below the TTCPA threshold before deciding (1 = the paper's first crossing); the CPA is their median",
    )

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


class ConfirmedDecisionRule:
    """The threshold rule of theory.md (estimator.DecisionRule) taken only after
    ``confirm_frames`` consecutive valid estimates below the TTCPA threshold.

    Why: at the ranges where the TTCPA first dips below a 2-3 s threshold the estimate is
    noisy (pixel quantisation of an 8-15 px image, docs/estimator.md), and a single outlier
    would decide. With ``confirm_frames = 1`` this is exactly the paper's rule.
    """

    def __init__(self, config: DecisionConfig):
        from estimator import DecisionRule

        self.config = config
        self.n = config.confirm_frames
        self.pair = config.pair()
        self._rule = DecisionRule(self.pair, zero_side=config.zero_side)
        self._recent: list = []
        self.decision = None

    def update(self, est):
        import math
        from dataclasses import replace as _replace

        import numpy as np

        if self.decision is not None or est is None:
            return None
        ok = math.isfinite(est.ttcpa_s) and 0.0 <= est.ttcpa_s < self.pair.ttcpa_s
        if not ok:
            self._recent.clear()
            return None
        self._recent.append(est)
        if len(self._recent) < self.n:
            return None
        med = {k: float(np.median([getattr(e, k) for e in self._recent])) for k in ("cpa_h", "cpa_v", "beta_cpa_rad")}
        self._rule.reset()
        d = self._rule.update(_replace(est, **med))
        self.decision = d
        return d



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
