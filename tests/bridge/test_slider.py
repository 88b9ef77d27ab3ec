"""The slider policies and when the bridge writes."""

from __future__ import annotations

import math

import pytest

from plc_runtime.bridge.link import held_inputs, rate_for
from plc_runtime.bridge.slider import SliderPolicy, SliderWriter


@pytest.mark.parametrize(
    ("policy", "fraction", "value"),
    [
        (SliderPolicy(), 0.0, 0.01),
        (SliderPolicy(), 0.5, 0.5),
        (SliderPolicy(), 1.0, 1.0),
        (SliderPolicy("floor", 0.005), 0.0, 0.005),
        (SliderPolicy("floor", 0.005), 0.003, 0.005),
        (SliderPolicy("zero"), 0.0, 0.0),
        (SliderPolicy("zero"), 0.3, 0.3),
        (SliderPolicy(), math.nan, 0.01),
        (SliderPolicy("zero"), math.nan, 0.0),
        (SliderPolicy("zero"), 7.0, 1.0),
    ],
)
def test_policy_values(policy: SliderPolicy, fraction: float, value: float) -> None:
    assert policy.value(fraction) == value


def test_every_policy_writes_at_most_the_floor_while_the_fraction_is_zero() -> None:
    for policy in (SliderPolicy(), SliderPolicy("zero"), SliderPolicy("floor", 0.001)):
        assert policy.value(0.0) <= 0.01


@pytest.mark.parametrize(("name", "floor"), [("floor", 0.02), ("floor", 0.0), ("pause", 0.01)])
def test_bad_policies_are_refused_with_the_rule(name: str, floor: float) -> None:
    with pytest.raises(ValueError, match="must be"):
        SliderPolicy(name, floor)


def test_writes_on_change_and_at_least_once_a_second() -> None:
    writer = SliderWriter(SliderPolicy())
    assert writer.due(1.0, 0.0) == 1.0
    writer.written(1.0, 0.0)
    assert writer.due(1.0, 0.5) is None
    assert writer.due(0.5, 0.6) == 0.5
    writer.written(0.5, 0.6)
    assert writer.due(0.5, 1.59) is None
    assert writer.due(0.5, 1.6) == 0.5  # the refresh
    writer.forget()
    assert writer.due(0.5, 1.61) == 0.5  # a new connection gets the value at once


def test_rate_follows_the_controller_version() -> None:
    assert rate_for((3, 15, 7, 0)) == 125.0
    assert rate_for((5, 11, 0, 0)) == 500.0


def test_held_inputs_are_read_from_the_refusal() -> None:
    message = "input recipe refused: speed_slider_mask=IN_USE, speed_slider_fraction=IN_USE"
    assert held_inputs(message) == ["speed_slider_mask", "speed_slider_fraction"]
