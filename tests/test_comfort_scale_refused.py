"""Commands that report no frequency-weighted acceleration refuse comfort.length_scale
(review3: bound, pareto, the sweep kinds and the tuning search accepted it and passed
over it): exit 2, one line naming the file and the field, nothing written."""

from __future__ import annotations

import pytest

from savgs_rig import cli
from savgs_rig.errors import ScenarioError
from savgs_rig.studies import tuning

SCALE = "comfort.length_scale=0.0667"


@pytest.mark.parametrize("argv", [
    ["bound", "scenarios/bump-c1.yaml"],
    ["pareto", "scenarios/highway-c1.yaml"],
    ["sweep", "scenarios/highway-c1.yaml", "weights"],
])
def test_commands_without_weighted_acceleration_refuse_the_scale(argv, tmp_path, capsys):
    out = tmp_path / "out"
    rc = cli.main([*argv, "--set", SCALE, "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1
    assert argv[1] in err[0] and "comfort.length_scale" in err[0]
    assert not out.exists()


def test_the_same_commands_run_without_it(tmp_path):
    # the refusal is the field's: the bound runs on the same scenario without it
    assert cli.main(["bound", "scenarios/bump-c1.yaml", "--out", str(tmp_path / "b")]) == 0


def test_tuning_refuses_the_scale():
    with pytest.raises(ScenarioError, match="comfort.length_scale"):
        tuning.tune_highway("scenarios/highway-c1.yaml", overrides=[SCALE])
