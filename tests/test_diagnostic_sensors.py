"""Sensors declared once: each sensor class declares, next to its model, what the diagnostic
agent watches of it (agents/diagnostic/sensors.py), and the agent dispatches on those declarations by sensor
name, not by message type."""

from __future__ import annotations

import gc
from typing import Any, ClassVar

import pytest

from agents.diagnostic.params import SENSOR_POLICIES, DiagnosticParams
from agents.diagnostic.sensors import PRODUCES, SENSOR_MODELS, SENSOR_ROLES, declarations
from eaauvs import PressureSample, Sensor, SonarSample


def test_the_built_in_sensors_declare_themselves_and_one_model_is_two_streams():
    d = declarations()
    assert {"pressure", "imu", "dvl", "sonar", "sonar_forward", "encoders", "camera", "ins", "battery", "leak",
            "internal_pressure"} <= set(d)
    # the altimeter and the obstacle sonar: one class, one sample model, two names, two products
    assert d["sonar"].sample is d["sonar_forward"].sample is SonarSample
    # the altimeter's, or the crawler's range to its hull (altitude-from-sonar with kind: range)
    assert (d["sonar"].produces, d["sonar_forward"].produces) == (("altitude", "range"), ("obstacle",))
    assert d["sonar"].declared_by == d["sonar_forward"].declared_by == "vehicles.sensors.sonar.Sonar"
    # the tables the agent and its parameters read are the declarations'
    assert SENSOR_MODELS["pressure"] is PressureSample and SENSOR_POLICIES["pressure"].spike_sigma_floor == 100.0
    assert PRODUCES["imu"] == ["attitude", "heading"] and SENSOR_ROLES["dvl"] == "dvl" and "sonar" not in SENSOR_ROLES
    assert DiagnosticParams().watch_sensors[:3] == ["pressure", "imu", "dvl"]


@pytest.fixture
def forget():
    """Classes defined by a test are dropped after it (Sensor.__subclasses__ holds them weakly)."""
    yield
    gc.collect()


def test_a_new_sensor_needs_no_edit_to_the_diagnostic_agent(forget):
    class Gauge(Sensor):  # a plug-in's sensor, declared next to its model
        name: ClassVar[str] = "gauge"
        diagnostics: ClassVar[dict[str, dict[str, Any]]] = {"gauge": {
            "sample": PressureSample, "policy": {"field": "pressure", "spike_sigma_floor": 50.0},
            "produces": ["depth/depth-from-gauge"], "role": "pressure"}}

    d = declarations()["gauge"]
    assert (d.sample, d.policy["spike_sigma_floor"], d.produces, d.role) == (
        PressureSample, 50.0, ("depth/depth-from-gauge",), "pressure")
    assert DiagnosticParams(watch_sensors=["gauge"]).watch_sensors == ["gauge"]  # known to the loader
    del Gauge


def test_a_declaration_that_lacks_a_part_or_takes_a_name_twice_is_refused_with_a_sentence(forget):
    class Broken(Sensor):
        diagnostics: ClassVar[dict[str, dict[str, Any]]] = {"broken": {"sample": PressureSample, "policy": {}}}

    with pytest.raises(TypeError, match=r"sensor 'broken'.*Broken lacks produces"):
        declarations()
    del Broken
    gc.collect()

    class Twin(Sensor):
        diagnostics: ClassVar[dict[str, dict[str, Any]]] = {"pressure": {
            "sample": PressureSample, "policy": {}, "produces": ["depth"]}}

    with pytest.raises(TypeError, match=r"sensor 'pressure' is declared twice: by .*PressureSensor and by .*Twin"):
        declarations()
    del Twin
