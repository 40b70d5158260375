"""Property tests of the scenario boundary: any document, any --set string gives a
valid Scenario or a ScenarioError of one line of at most 300 characters, never
another exception."""

import string

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from savgs_rig.cli import main
from savgs_rig.errors import MAX_MESSAGE_CHARS
from savgs_rig.scenario import (
    Scenario,
    ScenarioError,
    load_scenario,
    with_overrides,
)

FIELDS = ["name", "description", "configuration", "model", "duration_s", "timestep_s",
          "seed", "road", "controller", "vehicle", "k_eq_form", "type", "h_cam_m",
          "sample_dt_s", "eps_f_m", "exciter", "weights", "r1", "r2", "r3", "cutoff_hz",
          "link_range_deg", "actuator", "control_dt_s", "regularisation",
          "link_stroke_weight", "command_weight", "m_s_kg", "servo", "supply",
          "backlash_deg", "gear_friction_N_m", "dc_encoder_counts_per_rev", "junk", "<<"]
WORDS = ["C1", "C2", "linear", "multibody", "bump", "highway", "sine", "passive", "lqr",
         "lqr_filter_aware", "servo_ideal", "servo", "mg996r", "4.8V", "6V", "ideal", "post",
         "cam", "full", "simple"]

scalars = st.one_of(
    st.none(), st.booleans(),
    st.integers(min_value=-2**70, max_value=2**70),
    st.integers(min_value=10**300, max_value=10**320),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.001, 0.0005, 1.0, 8.0, 90.0, 0, 1, 2**63, -1]),
    st.sampled_from(WORDS),
    st.text(max_size=20),
    st.text(alphabet=string.printable, min_size=200, max_size=2000),
)
keys = st.one_of(st.sampled_from(FIELDS), st.text(max_size=10), st.integers(-3, 3))
data = st.recursive(
    scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=4),
                            st.dictionaries(keys, inner, max_size=6)),
    max_leaves=25)

VALID = {"name": "t", "configuration": "C1", "duration_s": 1.0, "timestep_s": 0.001,
         "road": {"type": "bump"}, "controller": {"type": "lqr"}}


def _check_outcome(fn):
    try:
        result = fn()
    except ScenarioError as exc:
        msg = str(exc)
        assert "\n" not in msg and "\r" not in msg, msg
        assert len(msg) <= MAX_MESSAGE_CHARS, msg
        return exc
    return result


def _dump(doc) -> str:
    return yaml.safe_dump(doc, allow_unicode=True, sort_keys=False)


FAST = settings(max_examples=150, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


@FAST
@given(doc=data)
def test_any_document(tmp_path, doc):
    f = tmp_path / "s.yaml"
    f.write_text(_dump(doc))
    out = _check_outcome(lambda: load_scenario(f))
    if not isinstance(out, ScenarioError):
        assert isinstance(out[0], Scenario)


@FAST
@given(extra=st.dictionaries(st.sampled_from(FIELDS), data, max_size=4),
       controller=st.dictionaries(st.sampled_from(FIELDS), data, max_size=4))
def test_near_valid_document(tmp_path, extra, controller):
    # Mostly valid documents reach the model checks, not only the type errors.
    doc = dict(VALID, **extra)
    doc["controller"] = dict(VALID["controller"], **controller)
    f = tmp_path / "s.yaml"
    f.write_text(_dump(doc))
    out = _check_outcome(lambda: load_scenario(f))
    if not isinstance(out, ScenarioError):
        scn = out[0]
        # derived runs (compare's passive one) stay valid or fail cleanly
        _check_outcome(lambda: with_overrides(scn, {"controller.type": "passive"}))


@FAST
@given(text=st.text(max_size=300))
def test_any_yaml_text(tmp_path, text):
    f = tmp_path / "s.yaml"
    f.write_text(text)
    _check_outcome(lambda: load_scenario(f))


@FAST
@given(key=st.one_of(st.sampled_from(["duration_s", "timestep_s", "seed", "road.type",
                                      "road.sample_dt_s", "controller.type",
                                      "controller.link_range_deg", "controller.weights.r1",
                                      "vehicle.m_s_kg", "name", "model", "k_eq_form",
                                      "controller.regularisation", "road", "a.b.c"]),
                     st.text(max_size=30)),
       value=st.one_of(st.text(max_size=60),
                       st.sampled_from([".inf", "-.inf", ".nan", "nan", "yes", "1e9",
                                        "1e-12", "9" * 5000, "[1, 2]", "{a: 1, a: 2}",
                                        "&a [*a]", "!!python/name:os.system", "multibody",
                                        "passive", "full", "0.002", "[100, 160]"])),
       sep=st.sampled_from(["=", " = ", ""]))
def test_any_set_override(tmp_path, key, value, sep):
    f = tmp_path / "s.yaml"
    f.write_text(_dump(VALID))
    out = _check_outcome(lambda: load_scenario(f, [f"{key}{sep}{value}"]))
    if not isinstance(out, ScenarioError):
        assert isinstance(out[0], Scenario)


@settings(max_examples=15, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(doc=data, item=st.text(max_size=40))
def test_cli_examples(tmp_path_factory, capsys, doc, item):
    # Through the CLI: a bad document or override is exit 2 and one short line.
    tmp = tmp_path_factory.mktemp("cli")
    f = tmp / "s.yaml"
    f.write_text(_dump(doc))
    out = tmp / "o"
    code = main(["run", str(f), "--out", str(out), "--no-record", "--set", item])
    err = capsys.readouterr().err.strip()
    # a random document is essentially never a valid scenario, and never runs here
    assert code == 2, err
    assert len(err.splitlines()) == 1 and err.startswith("savgs-rig: error: ")
    assert len(err) <= MAX_MESSAGE_CHARS + len("savgs-rig: error: ")
    assert not out.exists()


@pytest.mark.parametrize("levels", [2, 6, 9])
def test_alias_bombs_stay_small(tmp_path, levels):
    lines = ["a0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    for i in range(1, levels + 1):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]")
    lines.append(f"name: *a{levels}")
    f = tmp_path / "s.yaml"
    f.write_text("\n".join(lines) + "\n")
    exc = _check_outcome(lambda: load_scenario(f))
    assert isinstance(exc, ScenarioError)
    assert ("expands to more than" in str(exc)) == (levels >= 3)


def test_memory_estimate_matches_a_measured_run():
    # tracemalloc's peak over one run (numpy's buffers are traced) against
    # memory_estimate_bytes: linear model, filter-aware LQR, 40k steps.
    import gc
    import tracemalloc
    from pathlib import Path

    from savgs_rig import runner
    from savgs_rig.scenario import memory_estimate_bytes

    path = Path(__file__).resolve().parents[1] / "scenarios" / "thesis-bump-c1.yaml"
    scn = load_scenario(path, ["duration_s=8", "timestep_s=0.0002"])[0]
    runner.execute(load_scenario(path, ["duration_s=0.1"])[0])  # imports, tables
    gc.collect()
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        setup, trace, _ = runner.execute(scn)
        runner.summarise(setup, trace, scenario_path=str(path), total_wall_s=0.0)
        peak = tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()
    ratio = memory_estimate_bytes(scn) / peak
    assert 0.9 < ratio < 1.4, (memory_estimate_bytes(scn), peak)
