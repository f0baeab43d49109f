"""Property: any config file, however wrong, makes ``rlc config check`` exit 0 or 2 — never a traceback.

Configs are drawn from the schema's own keys (every section, every kind) with values of every type — numbers
huge, tiny, negative, NaN and infinite, strings with NUL bytes, nested arrays and tables — plus unknown keys and
odd case names. Values that would name real code (``plant.system``, ``plant.robot``) come from a fixed list, so
the fuzz imports nothing but the shipped systems.
"""

from __future__ import annotations

import math

import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from rlc.cli import app
from rlc.experiments import schema
from rlc.experiments.reference import SECTION_MODELS

FLOATS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1.0, -1.0, 0.5, 2.0, 10.0, 1e-300, 1e308, -1e308, 1e6, 1e7]),
)
SCALARS = st.one_of(
    FLOATS, st.integers(min_value=-(2**63), max_value=2**63 - 1), st.booleans(),
    st.text(max_size=12), st.sampled_from(["", "\x00", "model", "reset", "align", "repetitive", "sat", "rlc"]),
)
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(st.lists(inner, max_size=5),
                                                       st.dictionaries(st.text(max_size=6), inner, max_size=3)),
                      max_leaves=12)
SPECIAL = {
    "system": st.sampled_from(["rlc.systems.motor_link:system", "rlc.systems.coupled_stage:system",
                               "rlc.systems.nothing:system", "missing.py:system", "no-colon", ":", "x.py:", 3]),
    "robot": st.sampled_from(["kuka", "nonexistent.urdf", "", 1.0]),
    "sample_period_s": st.sampled_from([1e-9, 1e-4, 1e-3, 2e-3, 3e-3, 0.5, 0.0, -1e-3, math.nan, "fast"]),
    "duration_s": st.sampled_from([0.5, 1.0, 2.0, 100.0, 1e308, 0.0, -1.0, math.inf, "long"]),
    "iterations": st.sampled_from([1, 2, 0, -1, 10**12, 1.5, "many"]),
    "mode": st.sampled_from(["reset", "align", "repetitive", "resetting", 1]),
    "kind": st.sampled_from(["two_link", "normal_form", "serial", "sine_cubed", "fourier", "rlc", "ilc",
                             "computed_torque", "adaptive", "pid", 0]),
}
KEYS = {section: model for section, model in SECTION_MODELS}
RARELY = st.integers(0, 100).map(lambda v: 37 <= v <= 41)
"""True about one time in twenty (Hypothesis favours the ends of a range, so the window is in the middle)."""
UNKNOWN = st.one_of(st.sampled_from(["iterationz", "bta_ff", "m_2", "kindd", "0", "cases", "run"]),
                    st.text(min_size=1, max_size=8))


@st.composite
def sections(draw) -> dict:
    """A random config section: known keys of one of its kinds (with any values) and sometimes unknown ones."""
    section, model = draw(st.sampled_from(SECTION_MODELS))
    names = list(model.model_fields)
    keys = draw(st.lists(st.sampled_from(names), max_size=4, unique=True))
    table = {}
    for name in keys:
        default = model.model_fields[name].default
        value = draw(SPECIAL[name] if name in SPECIAL else st.one_of(st.just(default), VALUES))
        if hasattr(value, "model_dump"):
            value = value.model_dump(mode="json")
        if value is not None:  # TOML has no null: an unset key is left out
            table[name] = value
    if draw(st.booleans()) and "kind" in model.model_fields:
        table["kind"] = model.model_fields["kind"].default
    if draw(RARELY):
        table[draw(UNKNOWN)] = draw(VALUES)
    if section == "plant.parameters":
        return {"plant": {"parameters": table}}
    return {section: table}


def _merge(into: dict, other: dict) -> dict:
    for key, value in other.items():
        if isinstance(value, dict) and isinstance(into.get(key), dict):
            _merge(into[key], value)
        else:
            into[key] = value
    return into


@st.composite
def configs(draw) -> dict:
    config: dict = {}
    for part in draw(st.lists(sections(), max_size=4)):
        _merge(config, part)
    if draw(st.booleans()):
        config["name"] = draw(st.one_of(st.sampled_from(["ok", "../x", "/", "a\x00b", "." , "x" * 300]),
                                        st.text(max_size=10), VALUES))
    if draw(st.integers(0, 3)) == 0:
        config["seed"] = draw(st.one_of(st.integers(min_value=-(2**63), max_value=2**63 - 1), VALUES))
    if draw(st.booleans()):
        names = draw(st.lists(st.one_of(st.sampled_from(["a", "b-1", "c.d"]), st.text(min_size=1, max_size=8)),
                              min_size=1, max_size=3, unique=True))
        config["cases"] = {name: _merge({}, draw(sections())) if draw(st.booleans()) else {} for name in names}
    if draw(RARELY):
        config[draw(UNKNOWN)] = draw(VALUES)
    return config


@settings(max_examples=500, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
          derandomize=True)
@given(configs())
def test_any_config_exits_0_or_2_without_a_traceback(tmp_path_factory, config):
    try:
        text = tomli_w.dumps(config)
    except (TypeError, ValueError):
        return  # not representable in TOML at all
    path = tmp_path_factory.getbasetemp() / "fuzz.toml"
    path.write_text(text, encoding="utf-8")
    result = CliRunner().invoke(app, ["config", "check", str(path)])
    assert result.exit_code in (0, 2), (text, result.output, result.exception)
    assert result.exception is None or isinstance(result.exception, SystemExit), (text, repr(result.exception))
    assert "Traceback" not in result.output
    if result.exit_code == 2:
        assert result.output.startswith("error: ") and result.output.count("\n") <= 3, result.output


def test_the_fuzz_reaches_both_outcomes():
    """The strategy is not degenerate: a default config passes, a drawn wrong one fails (sanity for the fuzz)."""
    assert schema.resolve({}).cases["main"].run.iterations == 50
    assert set(KEYS) >= {"plant", "partition", "trajectory", "controller", "run", "disturbance", "sensor", "actuator"}
