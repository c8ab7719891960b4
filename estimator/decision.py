"""Threshold decision rule (docs/theory.md, section 5.2 and Table 7).

A decision is taken at the first estimate whose TTCPA falls below the pair's TTCPA
threshold; collision is declared when the estimated CPA (horizontal or vertical, as the
pair says) is below its threshold. The avoidance side is away from the intruder's closest
point: ``beta_CPA > 0`` (closest point to the right) -> turn ``"left"``, ``beta_CPA < 0`` ->
``"right"``; ``beta_CPA == 0`` (dead ahead, or a degenerate zero-miss direction) ->
the configured ``zero_side``, ``"right"`` by default as in the rules of the air for a head-on
meeting. ``beta_CPA = pi`` (behind) counts as positive (wrapping to (-pi, pi]).

Estimates are skipped (no decision) when their TTCPA is non-finite or negative (the closest
point has passed, or the geometry is degenerate) or when the CPA the pair uses is not finite.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Literal

from .core import CpaEstimate

__all__ = ["ThresholdPair", "TABLE7_PAIRS", "Decision", "DecisionRule", "decide", "avoidance_side"]

Side = Literal["left", "right"]


@dataclass(frozen=True)
class ThresholdPair:
    """One threshold pair: ``ttcpa_s`` with exactly one of ``cpa_h`` or ``cpa_v``.

    CPA thresholds are in units of R (the intruder's wingspan), like the estimates; a
    ``cpa_v`` threshold is compared with ``|cpa_v|``.
    """

    ttcpa_s: float
    cpa_h: float | None = None
    cpa_v: float | None = None

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ``ValueError('field: reason')`` for an invalid pair."""
        if not (isinstance(self.ttcpa_s, (int, float)) and math.isfinite(self.ttcpa_s) and self.ttcpa_s > 0):
            raise ValueError(f"ttcpa_s: must be finite and > 0, got {self.ttcpa_s!r}")
        if (self.cpa_h is None) == (self.cpa_v is None):
            raise ValueError("cpa_h: give exactly one of cpa_h and cpa_v")
        for name in ("cpa_h", "cpa_v"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be finite and > 0, got {v!r}")


#: The five pairs of the flight test (theory.md Table 7), in the table's order (no. 1-5).
TABLE7_PAIRS: tuple[ThresholdPair, ...] = (
    ThresholdPair(ttcpa_s=3.0, cpa_h=26.0),
    ThresholdPair(ttcpa_s=3.0, cpa_h=20.0),
    ThresholdPair(ttcpa_s=2.0, cpa_h=20.0),
    ThresholdPair(ttcpa_s=3.0, cpa_v=5.0),
    ThresholdPair(ttcpa_s=3.0, cpa_v=20.0),
)


@dataclass(frozen=True)
class Decision:
    """The decision taken at ``t_s`` (s): ``collision`` declared or not, the avoidance
    ``side`` and the estimates it was based on (``cpa_*_est`` in units of R, ``cpa_v_est``
    signed, Y down)."""

    t_s: float
    collision: bool
    side: Side
    ttcpa_est_s: float
    cpa_h_est: float
    cpa_v_est: float
    beta_cpa_est_rad: float
    pair: ThresholdPair


def avoidance_side(beta_cpa_rad: float, zero_side: Side = "right") -> Side:
    """Turn away from the intruder: ``beta > 0`` -> ``"left"``, ``beta < 0`` -> ``"right"``,
    ``beta == 0`` -> ``zero_side``."""
    if beta_cpa_rad > 0:
        return "left"
    if beta_cpa_rad < 0:
        return "right"
    return zero_side


class DecisionRule:
    """Streaming decision for one threshold pair.

    ``update(estimate)`` returns the :class:`Decision` at the first estimate that triggers
    it and None otherwise (before and after); ``decision`` keeps the one taken.
    ``use_p1=True`` uses the horizontal closest point P1 (``ttcpa_x_s``, ``cpa_h_x``,
    ``cpa_v_x``, ``beta_cpa_x_rad``) instead of the 3D minimum, as the flight test's
    horizontal-only avoidance did.
    """

    def __init__(self, pair: ThresholdPair, zero_side: Side = "right", use_p1: bool = False):
        pair.validate()
        if zero_side not in ("left", "right"):
            raise ValueError(f"zero_side: must be 'left' or 'right', got {zero_side!r}")
        self.pair = pair
        self.zero_side: Side = zero_side
        self.use_p1 = bool(use_p1)
        self.decision: Decision | None = None

    def reset(self) -> None:
        """Forget a decision taken."""
        self.decision = None

    def update(self, est: CpaEstimate | None) -> Decision | None:
        """Feed one estimate (None is ignored); the decision if this estimate takes it."""
        if est is None or self.decision is not None:
            return None
        if self.use_p1:
            ttcpa, cpa_h, cpa_v, beta = est.ttcpa_x_s, est.cpa_h_x, est.cpa_v_x, est.beta_cpa_x_rad
        else:
            ttcpa, cpa_h, cpa_v, beta = est.ttcpa_s, est.cpa_h, est.cpa_v, est.beta_cpa_rad
        if not (math.isfinite(ttcpa) and ttcpa >= 0.0) or not ttcpa < self.pair.ttcpa_s:
            return None
        if self.pair.cpa_h is not None:
            if not math.isfinite(cpa_h):
                return None
            collision = cpa_h < self.pair.cpa_h
        else:
            if not math.isfinite(cpa_v):
                return None
            collision = abs(cpa_v) < self.pair.cpa_v
        self.decision = Decision(
            t_s=est.t_s,
            collision=bool(collision),
            side=avoidance_side(beta, self.zero_side),
            ttcpa_est_s=ttcpa,
            cpa_h_est=cpa_h,
            cpa_v_est=cpa_v,
            beta_cpa_est_rad=beta,
            pair=self.pair,
        )
        return self.decision


def decide(
    estimates: Iterable[CpaEstimate | None],
    pair: ThresholdPair,
    zero_side: Side = "right",
    use_p1: bool = False,
) -> Decision | None:
    """The decision over a time-ordered sequence of estimates (None if never triggered)."""
    rule = DecisionRule(pair, zero_side, use_p1)
    for est in estimates:
        d = rule.update(est)
        if d is not None:
            return d
    return None
