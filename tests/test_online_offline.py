"""Online equals offline: for every run of a small analytic campaign, each Table 7 pair flown as
the loop's decision rule under both presets, the loop's decision (time, collision, side) is
the one ``encsim tune`` computes from the same frames.parquet (sim/offline/consistency.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from sim.offline.consistency import compare_decisions, fly_decision_variants
from sim.scenario.campaign import load_campaign

CAMPAIGN = """
name = "oo"
base = "paper_close"
runs = 4
root_seed = 86  # with the refit of issue 15 (second round) seed 77 decides only to the left: the sunlit intruders of the negative offsets are seen late
sensor = "analytic"
avoidance = "paired"
duration_s = 30.0

[scenario.geometry]
time_to_cpa_s = 18.0

[params.side_offset_m]
dist = "grid"
values = [-18.0, -4.0, 9.0, 32.0]

[params.vertical_offset_m]
dist = "choice"
values = [0.0, 4.0, 12.0]
"""


@pytest.mark.slow  # flies 80 JSBSim encounters (about a minute)
def test_loop_decisions_equal_tune_replay(tmp_path: Path) -> None:
    path = tmp_path / "oo.toml"
    path.write_text(CAMPAIGN)
    camp = load_campaign(str(path))
    variants = fly_decision_variants(camp, tmp_path / "results")
    checks = [compare_decisions(d, preset, no) for preset, no, d in variants]
    assert len(checks) == 10
    for c in checks:
        assert c.n_runs == 8 and c.ok, (c.preset, c.table7_no, c.mismatches)
    # not vacuous: decisions of both verdicts in both presets, and of both sides
    for preset in ("paper", "robust"):
        mine = [c for c in checks if c.preset == preset]
        decided = sum(c.n_decided_online for c in mine)
        coll = sum(c.n_collision_online for c in mine)
        assert coll > 0 and decided - coll > 0, (preset, decided, coll)
    left, decided = sum(c.n_left_online for c in checks), sum(c.n_decided_online for c in checks)
    assert 0 < left < decided, (left, decided)
