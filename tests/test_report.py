"""The HTML campaign report: written from a synthetic campaign, links resolve, bad input."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from sim.offline.report import report_main, write_report
from sim.offline.synthetic import write_synthetic_campaign
from sim.offline.tune import TuneConstraints, TuneInputError, tune, write_tune_outputs


def _links(index: Path) -> list[str]:
    return re.findall(r"(?:src|href)='([^']+)'", index.read_text())


@pytest.mark.slow  # ~6 s idle (a tune sweep and a report): the fast suite stays under a minute
def test_report_runs_tune_and_links_existing_pngs(tmp_path: Path) -> None:
    camp = write_synthetic_campaign(tmp_path / "camp", 80, seed=2, paired=True, sensors=("analytic", "rendered"))
    index = write_report(camp.result_dir)
    assert index == camp.result_dir / "report" / "index.html"
    assert (camp.result_dir / "tune" / "tune.json").is_file()  # tune ran with defaults
    text = index.read_text()
    assert text.startswith("<!DOCTYPE html>") and text.rstrip().endswith("</html>")
    images = re.findall(r"<img src='([^']+)'", text)
    assert {"roc.png", "nomogram_cpa_h.png", "nomogram_cpa_v.png", "ttcpa_error.png", "cpa_error.png",
            "beta_error.png", "k_error.png"} <= set(images)
    ids = set(re.findall(r"id='([^']+)'", text))
    for link in _links(index):
        assert not link.startswith(("/", "http")), link
        if link.startswith("#"):
            assert link[1:] in ids, link
        else:
            assert (index.parent / link).is_file(), link
    # summary first: what was flown, the risk ratio, the recommendation, then the details
    assert text.index("id='summary'") < text.index("Risk ratio") < text.index("Recommended pair") < text.index("id='safety'")
    assert "sensor analytic" in text and "sensor rendered" in text  # one risk ratio per sensor
    assert "no trajectories.parquet" in text  # synthetic folders keep none: said, not an empty plot
    assert "safety_pairs.png" in images
    # every table scrolls inside its own box instead of widening the page
    assert text.count("<table>") == text.count("<div class='scroll'><table>")
    for heading in ("Manifest", "Run outcomes", "Table 7 pairs", "Per-sensor rates", "Paired runs", "Estimation error",
                    "Flight-test style encounter table", "Recommended pair"):
        assert heading in text, heading
    assert "analytic missed rate" in text and "rendered missed rate" in text
    assert "with avoidance" in text and "open loop" in text


def test_report_uses_existing_tune_results(tmp_path: Path) -> None:
    camp = write_synthetic_campaign(tmp_path / "c2", 40, seed=4)
    res = tune(camp.result_dir, [2.0, 3.0], [20.0], [5.0], truth_h_m=17.5, truth_v_m=8.0,
               constraints=TuneConstraints(max_missed_rate=0.5), decision="paper")
    write_tune_outputs(res, plots=False)
    index = write_report(camp.result_dir)
    text = index.read_text()
    assert "≤ 17.5 m" in text and "≤ 8 m" in text and "Per-sensor" not in text and "Paired runs" not in text
    assert "decision rule <b>paper</b>" in text and "Table 7 pairs (decision rule paper)" in text
    assert "tune ran with --no-plots" in text  # plots were skipped: each one says so, nothing dangling is linked
    assert all((index.parent / link).is_file() for link in _links(index) if not link.startswith(("../", "#")))
    assert "no paired runs" in text and "Risk ratio: none" in text
    summary = json.loads((camp.result_dir / "tune" / "tune.json").read_text())
    assert summary["settings"]["truth_h_m"] == 17.5 and summary["preset"] == "paper"


def test_report_bad_input(tmp_path: Path, capsys) -> None:
    with pytest.raises(TuneInputError, match="result folder not found"):
        write_report(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(TuneInputError, match=r"manifest\.json: file not found"):
        write_report(tmp_path / "empty")
    assert report_main([str(tmp_path / "empty")]) == 2
    err = capsys.readouterr().err
    assert "manifest.json: file not found" in err and "Traceback" not in err


def test_volume_option_reaches_tune_and_report(tmp_path: Path, capsys) -> None:
    from sim.offline.tune import tune_main

    camp = write_synthetic_campaign(tmp_path / "c3", 30, seed=5, paired=True)
    assert tune_main([str(camp.result_dir), "--no-plots", "--volume", "box:30:10"]) == 0
    out = capsys.readouterr().out
    assert "risk ratio (box, " in out
    safety = json.loads((camp.result_dir / "tune" / "safety.json").read_text())
    assert safety["headline_volume"] == "box" and [v["name"] for v in safety["volumes"]][:2] == ["box", "snmac"]
    text = write_report(camp.result_dir).read_text()
    assert "box (30 m horizontally, ±10 m vertically)" in text  # the report reuses tune's volumes
    assert report_main([str(camp.result_dir), "--volume", "nope"]) == 2
    assert tune_main([str(camp.result_dir), "--no-plots", "--volume", "a:1:1", "--volume", "a:2:2"]) == 2
    err = capsys.readouterr().err
    assert "unknown" in err and "given more than once" in err and "Traceback" not in err
