"""One source per setting: a core's dataclass declares default, unit, range, choices and
size once; the node's parameter table is generated from it and the core validates with the
same function (rsc_common.config, rsc_common.params.specs_of / config_from)."""

from __future__ import annotations

from dataclasses import dataclass

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rsc_common.config import setting, validate
from rsc_common.params import ParamSpec, config_from, specs_of


@dataclass(frozen=True)
class Probe:
    rate: float = setting(2.0, "Growth rate", unit="N/s", low=0.0, high=10.0, param="probe_rate")
    frames: int = setting(3, "Frames", unit="frames", low=1, high=100)
    mode: str = setting("a", "Mode", choices=("a", "b"), read_only=True)
    gains: tuple[float, ...] = setting((1.0, 2.0, 3.0), "Gains per axis", unit="1", low=0.0, high=5.0, size=3)
    not_a_setting: int = 7

    def __post_init__(self) -> None:
        validate(self)


def test_the_parameter_table_is_generated_from_the_dataclass():
    specs = {s.name: s for s in specs_of(Probe)}
    assert list(specs) == ["probe_rate", "frames", "mode", "gains"]  # field order, param names
    assert specs["probe_rate"] == ParamSpec("probe_rate", 2.0, "Growth rate [N/s].", low=0.0, high=10.0)
    assert specs["mode"].choices == ("a", "b") and specs["mode"].read_only
    g = specs["gains"]
    assert g.default == [1.0, 2.0, 3.0] and g.size == 3 and (g.low, g.high) == (0.0, 5.0)
    assert [s.name for s in specs_of(Probe, exclude=("mode",))] == ["probe_rate", "frames", "gains"]
    assert [s.name for s in specs_of(Probe, only=("frames",))] == ["frames"]


def test_config_from_parameter_values_and_validation_through_the_same_check():
    p = config_from(Probe, {"probe_rate": 4, "frames": 5, "gains": [0.0, 1.0, 5.0]})
    assert p == Probe(rate=4, frames=5, gains=(0.0, 1.0, 5.0))
    with pytest.raises(ValueError, match=r"parameter 'probe_rate' = 11.0 is above its maximum 10.0"):
        Probe(rate=11.0)
    with pytest.raises(ValueError, match=r"parameter 'frames' must be of type int, got float 2.0"):
        Probe(frames=2.0)
    with pytest.raises(ValueError, match=r"parameter 'mode' = 'c' is not one of \['a', 'b'\]"):
        Probe(mode="c")
    with pytest.raises(ValueError, match=r"parameter 'gains' must have 3 elements, got 2"):
        Probe(gains=(1.0, 2.0))
    with pytest.raises(ValueError, match=r"parameter 'gains' = 6.0 is above its maximum 5.0"):
        Probe(gains=(1.0, 6.0, 1.0))  # per element
    with pytest.raises(ValueError, match=r"parameter 'probe_rate' must be finite, got nan"):
        Probe(rate=float("nan"))


@settings(max_examples=200, deadline=None)
@given(rate=st.one_of(st.floats(allow_nan=True), st.integers(-100, 100), st.text(max_size=3), st.booleans()),
       gains=st.lists(st.floats(-10, 10), max_size=4))
def test_a_value_the_node_accepts_is_a_value_the_core_accepts(rate, gains):
    specs = {s.name: s for s in specs_of(Probe)}
    node_ok = specs["probe_rate"].check(rate) is None and specs["gains"].check(gains) is None
    try:
        Probe(rate=rate, gains=tuple(gains))
        core_ok = True
    except ValueError:
        core_ok = False
    assert node_ok == core_ok
