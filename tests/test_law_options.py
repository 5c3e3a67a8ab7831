"""Every law's own keys live in its registry entry (``LawEntry.options``,
the ``[law.options]`` table), with their checks; the ``[law]`` keys earlier
versions had for them (``norm_optimal_weight``, ``gradient_step``, ``angle``,
...) are still read, as that law's options, so configurations and run
folders written before still load and resume."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest
from test_durability import with_law_table_of_then
from test_trust import errors_of, history_rows, run, short_data

from pyilc.errors import ConfigError
from pyilc.experiment.config import LawConfig, for_law, from_dict
from pyilc.laws.registry import law_entry, law_names

DATA = Path(__file__).parent / "data"


@pytest.mark.parametrize("law, then, now", [
    ("norm-optimal", {"norm_optimal_weight": 1e-8, "norm_optimal_q_cutoff_hz": 2.0, "norm_optimal_solver": "dense",
                      "model_update": "every-trial"},
     {"weight": 1e-8, "q_cutoff_hz": 2.0, "solver": "dense", "model_update": "every-trial"}),
    ("gradient", {"gradient_step": 0.5, "gradient_adjoint": "model", "linearisation": "trajectory"},
     {"step": 0.5, "adjoint": "model", "linearisation": "trajectory"}),
    ("gradient-cg", {"gradient_adjoint": "model"}, {"adjoint": "model"}),
    ("ocl-pd-beta", {"angle": "none"}, {"angle": "none"}),
])
def test_the_keys_of_earlier_versions_are_the_laws_options(law, then, now):
    old = from_dict({"plant": {"stop_time": 1.0}, "law": {"name": law, **then}})
    new = from_dict({"plant": {"stop_time": 1.0}, "law": {"name": law, "options": now}})
    assert old == new
    assert {k: new.law.options[k] for k in now} == now  # given values, not the defaults
    assert set(new.law.options) == set(law_entry(law).options)  # every option resolved, the rest defaults


def test_a_law_without_options_has_none_and_the_built_in_ones_are_declared_with_their_meaning():
    assert LawConfig(name="ocl-pd").options == {} and LawConfig(name="norm-optimal").options["weight"] == 1e-10
    for name in law_names():
        entry = law_entry(name)
        for key in entry.options:
            assert entry.option(key).description, f"{name}'s option {key} says nothing of what it means"
        assert set(entry.aliases.values()) <= set(entry.options)


@pytest.mark.parametrize("law", ["ocl-pd-beta", "norm-optimal"])
def test_a_law_table_as_version_0_1_wrote_it_loads_to_the_same_configuration(law):
    """tests/data holds the [law] table pyilc 0.1 wrote for short_data's run: every law's keys, at their defaults
    but the law's own."""
    table = tomllib.loads((DATA / f"law_table_0.1_{law}.toml").read_text())["law"]
    assert table["norm_optimal_weight"] == 1e-10 and table["options"] == {}
    data = short_data(Path("build/fmi2/FlexibleArm.fmu"), 6)
    assert from_dict({**data, "law": table}) == from_dict({**data, "law": {**data["law"], "name": law}})


def test_a_norm_optimal_run_folder_written_before_resumes_to_the_uninterrupted_history(fmus, tmp_path):
    data = short_data(fmus[2], 4, name="norm-optimal")
    run(data, tmp_path / "whole")
    out = tmp_path / "resumed"
    run({**data, "trials": 2}, out)
    text = (out / "config.toml").read_text()
    assert "options = { weight = 1e-10," in text
    (out / "config.toml").write_text(with_law_table_of_then(text, "norm-optimal").replace("trials = 4", "trials = 2"))
    run(data, out)
    assert errors_of(history_rows(out)) == errors_of(history_rows(tmp_path / "whole"))
    assert "norm_optimal_weight" not in (out / "config.toml").read_text()  # rewritten for more trials, as now


def test_a_key_of_another_law_is_left_out_at_its_default_and_refused_otherwise():
    assert from_dict({"law": {"name": "p", "angle": "latest", "gradient_step": 1.0}}).law.options == {}
    with pytest.raises(ConfigError, match=r"^law.gradient_step = 0.5 is a key of gradient \(law.options.step\), not "
                                          r"of law.name = 'ocl-pd-beta': leave it out$"):
        from_dict({"law": {"gradient_step": 0.5}})
    with pytest.raises(ConfigError, match=r"^law.angle = 'none' is a key of ocl-pd-beta \(law.options.angle\), not "
                                          r"of law.name = 'ocl-pd': leave it out$"):
        from_dict({"law": {"name": "ocl-pd", "angle": "none"}})
    with pytest.raises(ConfigError, match=r"^unknown key law.options.weight; law 'ocl-pd' has options: none$"):
        from_dict({"law": {"name": "ocl-pd", "options": {"weight": 1e-8}}})


def test_an_option_given_both_ways_is_refused():
    with pytest.raises(ConfigError, match=r"^law.norm_optimal_weight = 1e-08 and law.options.weight = 1e-06: give "
                                          r"it once, as law.options.weight$"):
        from_dict({"law": {"name": "norm-optimal", "norm_optimal_weight": 1e-8, "options": {"weight": 1e-6}}})


@pytest.mark.parametrize("law, options, message", [
    ("norm-optimal", {"weight": 0.0}, r"law.options.weight = 0.0 must be > 0"),
    ("norm-optimal", {"weight": "small"}, r"law.options.weight = 'small' must be a finite number"),
    ("norm-optimal", {"q_cutoff_hz": 500.0}, r"law.options.q_cutoff_hz = 500.0 must be in \[0, 500\) Hz"),
    ("norm-optimal", {"solver": "lu"}, r"law.options.solver = 'lu' must be one of auto, dense, riccati"),
    ("gradient", {"step": 0.0}, r"law.options.step = 0.0 must be in \(0, 2\)"),
    ("gradient-cg", {"adjoint": "reverse"}, r"law.options.adjoint = 'reverse' must be one of auto, plant, model"),
    ("ocl-pd-beta", {"angle": "earliest"}, r"law.options.angle = 'earliest' must be one of latest, none"),
])
def test_each_option_is_checked_by_its_law(law, options, message):
    with pytest.raises(ConfigError, match="^" + message):
        from_dict({"law": {"name": law, "options": options}})


def test_one_configuration_serves_every_law_of_a_comparison():
    """for_law (compare, and a sweep's laws) leaves out the options only another law has."""
    data = {"plant": {"stop_time": 1.0}, "law": {"name": "norm-optimal", "options": {"weight": 1e-8}}}
    assert for_law(data, "ocl-pd").law.options == {}
    assert for_law(data, "gradient").law.options["step"] == 1.0
    assert for_law(data, "norm-optimal").law.options["weight"] == 1e-8
    then = {"plant": {"stop_time": 1.0}, "law": {"name": "norm-optimal", "norm_optimal_weight": 1e-8}}
    assert for_law(then, "ocl-pd-beta").law.options == {"angle": "latest"}
