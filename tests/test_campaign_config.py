"""Campaign files: sampling is deterministic and validated before any run starts."""

import pytest

from sim.scenario.campaign import load_campaign
from sim.core.config import ConfigError

# crossing_broad expands 4000 run specs (~7 s idle): slow, so the fast suite stays under a minute.
SHIPPED = ["smoke", "paper_replica_close", "paper_replica_far", pytest.param("crossing_broad", marks=pytest.mark.slow)]


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_campaigns_validate(name):
    camp = load_campaign(name)
    specs = camp.run_specs()
    assert len(specs) == camp.runs * (2 if camp.avoidance == "paired" else 1)


def test_sampling_is_deterministic_and_per_run():
    a = load_campaign("smoke").run_specs()
    b = load_campaign("smoke").run_specs()
    assert [(s.run_id, s.seed, s.params) for s in a] == [(s.run_id, s.seed, s.params) for s in b]
    # Adding runs does not change the earlier ones (one SeedSequence child per run index).
    n = load_campaign("smoke").runs
    c = load_campaign("smoke", runs=n + 3).run_specs()
    assert [(s.seed, s.params) for s in c[: len(a)]] == [(s.seed, s.params) for s in a]
    seeds = {s.seed for s in a}
    assert len(seeds) == n
    # Paired: the same encounter (seed, parameters) flown open loop and with avoidance.
    assert (a[0].seed, a[0].avoid, a[1].seed, a[1].avoid) == (a[1].seed, False, a[0].seed, True)
    assert a[0].scenario.geometry.side_offset_m == a[0].params["side_offset_m"]


def test_grid_cycles_cells(tmp_path):
    p = tmp_path / "g.toml"
    p.write_text('name = "g"\nbase = "paper_close"\nruns = 6\n[params.side_offset_m]\ndist = "grid"\nvalues = [0.0, 10.0, 20.0]\n')
    vals = [s.params["side_offset_m"] for s in load_campaign(p).run_specs()]
    assert vals == [0.0, 10.0, 20.0, 0.0, 10.0, 20.0]


@pytest.mark.parametrize(
    "body, field, reason",
    [
        ('base = "paper_close"\nrnus = 3\n', "rnus", "did you mean 'runs'"),
        ('runs = 3\n', "base", "required"),
        ('base = "nope"\n', "base", "no such file"),
        ('base = "paper_close"\nsensor = "radar"\n', "sensor", "must be one of"),
        ('base = "paper_close"\navoidance = "maybe"\n', "avoidance", "must be one of"),
        ('base = "paper_close"\n[params.side_offset]\ndist = "uniform"\nlow = 0\nhigh = 1\n', "params.side_offset", "did you mean 'side_offset_m'"),
        ('base = "paper_close"\n[params.side_offset_m]\ndist = "uniform"\nlow = 5\nhigh = 1\n', "params.side_offset_m.high", "greater than low"),
        ('base = "paper_close"\n[params.side_offset_m]\ndist = "beta"\n', "params.side_offset_m.dist", "must be one of"),
        ('base = "paper_close"\n[params.altitude_m]\ndist = "uniform"\nlow = 0\nhigh = 100\n', "params.altitude_m", "must be > 10.0"),
        ('base = "paper_close"\n[params.wind_at_20ft_mps]\ndist = "choice"\nvalues = [4.0, 50.0]\n', "params.wind_at_20ft_mps", "must be <= 40"),
        ('base = "paper_close"\n[params.turbulence_severity]\ndist = "choice"\nvalues = [1, 3]\n', "params.turbulence_severity", "has no effect at 120-135 m ASL"),
    ],
)
def test_bad_campaign_errors(tmp_path, body, field, reason):
    p = tmp_path / "bad.toml"
    p.write_text('name = "bad"\n' + body)
    with pytest.raises(ConfigError) as err:
        load_campaign(p)
    assert err.value.field_path == field, str(err.value)
    assert reason in str(err.value) and str(p) in str(err.value)
