"""The message builders (``make_*``) accept, convert and refuse what their models' ``model_validate`` does.

Each builder takes its model's fields as arguments; for a table of inputs (plain, converted by pydantic,
and refused: NaN, infinities, wrong shapes and types, values out of range, a missing field, a DVL
velocity without bottom lock) it must give the model ``model_validate`` gives, to the bit, or refuse it
with the same errors.
"""

from __future__ import annotations

import inspect
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pydantic import ValidationError

from eaauvs._messages import (AcquisitionContext, ActuatorCommand, Prediction, Representation, ScalarSample,
                              Setpoint, Truth, make_command, make_context, make_prediction, make_representation,
                              make_setpoint, make_truth)
from eaauvs._sensor_messages import (BatterySample, DvlSample, EncoderSample, ImuSample, InsSample,
                                     InternalPressureSample, LeakSample, PressureSample, SonarSample,
                                     make_battery_sample, make_dvl_sample, make_encoder_sample, make_imu_sample,
                                     make_ins_sample, make_internal_pressure_sample, make_leak_sample,
                                     make_pressure_sample, make_sonar_sample)

from conftest import REPO, bits, refusal

CTX = AcquisitionContext(stamp=1.5, position=(1.0, 2.0, 3.0), attitude=(0.1, 0.2, 0.3))
V = (0.1, -0.0, 3.5)
ETA, NU = (1.0, 2.0, 3.0, 0.1, 0.2, 0.3), (1.0, 0.0, 0.0, 0.0, 0.0, 0.01)
MISSING = object()  # an argument left out: the builder's default if it has one, else the field is missing

# (builder, model, accepted arguments (plain, and converted by pydantic), refused arguments), each a dict
TABLE: list[tuple[Any, type, list[dict[str, Any]], list[dict[str, Any]]]] = [
    (make_context, AcquisitionContext,
     [dict(stamp=1.0), dict(stamp=2.5, position=(1.0, -2.0, 3.0), depth=3.0, attitude=(0.1, 0.2, -3.1), altitude=12.0),
      dict(stamp=0.0, position=(1, 2, 3)), dict(stamp=0.0, attitude=[0.1, 0.2, 0.3]),
      dict(stamp=0.0, depth=np.float64(2.0)), dict(stamp=1, altitude=-0.0)],
     [dict(stamp=math.nan), dict(stamp=0.0, depth=math.inf), dict(stamp=0.0, position=(0.0, math.nan, 0.0)),
      dict(stamp=0.0, attitude=(0.0, 1.0)), dict(stamp=0.0, attitude=(0.0, 1.0, 2.0, 3.0)), dict(stamp=None),
      dict(stamp="now"), dict(stamp=MISSING)]),
    (make_representation, Representation,
     [dict(kind="navigation", source="navigation", stamp=1.5, seq=3, confidence=0.9, context=CTX,
           value={"x": 1.0, "y": -2.5, "n": 4, "mode": "dr", "locked": True, "q": None}),
      dict(kind="depth", source="depth-from-pressure", stamp=0.0, seq=0, value={}, confidence=0.0, context=CTX,
           valid=False, reason="stuck"),
      dict(kind="range", source="sonar", stamp=2.0, seq=7, value={"range": 1e300}, confidence=1.0, context=CTX),
      dict(kind="attitude", source="ahrs", stamp=1.0, seq=1, value={"phi": np.float64(0.25)}, confidence=0.5,
           context=CTX),
      dict(kind="track", source="obstacle", stamp=1.0, seq=1, value={"points": [1.0, 2], "nested": {"a": 1.0}},
           confidence=1, context=CTX),
      dict(kind="depth", source="d", stamp=1, seq=2, value={"depth": 1.0}, confidence=0.5, context=CTX.model_dump())],
     [dict(kind="depth", source="d", stamp=1.0, seq=0, value={"depth": math.nan}, confidence=0.5, context=CTX),
      dict(kind="depth", source="d", stamp=1.0, seq=0, value={"depth": math.inf}, confidence=0.5, context=CTX),
      dict(kind="depth", source="d", stamp=1.0, seq=0, value={"depth": 1.0}, confidence=1.5, context=CTX),
      dict(kind="depth", source="d", stamp=1.0, seq=0, value={"depth": 1.0}, confidence=-0.1, context=CTX),
      dict(kind="depth", source="d", stamp=1.0, seq=0, value={"depth": 1.0}, confidence=math.nan, context=CTX),
      dict(kind="", source="d", stamp=1.0, seq=0, value={"depth": 1.0}, confidence=0.5, context=CTX),
      dict(kind="depth", source="", stamp=1.0, seq=0, value={"depth": 1.0}, confidence=0.5, context=CTX),
      dict(kind="depth", source="d", stamp=1.0, seq=-1, value={"depth": 1.0}, confidence=0.5, context=CTX),
      dict(kind="depth", source="d", stamp=math.nan, seq=0, value={"depth": 1.0}, confidence=0.5, context=CTX),
      dict(kind="depth", source="d", stamp=1.0, seq=0, value={1: 1.0}, confidence=0.5, context=CTX),
      dict(kind="depth", source="d", stamp=1.0, seq=0, value=[1.0], confidence=0.5, context=CTX),
      dict(kind="depth", source="d", stamp=1.0, seq=0, value={"depth": 1.0}, confidence=0.5, context=None),
      dict(kind="depth", source="d", stamp=1.0, seq=0, value={"depth": 1.0}, confidence=0.5, context=MISSING)]),
    (make_command, ActuatorCommand,
     [dict(t=1.0, value=-0.25, source="autopilot"), dict(t=0.0, value=1500.0, source="a", unit="rpm"),
      dict(t=2.0, value=3, source="a"), dict(t=2.0, value=np.float64(0.5)),
      dict(t=1.0, value="1")],  # lax: pydantic converts a numeric string
     [dict(t=1.0, value=math.nan), dict(t=math.inf, value=0.0), dict(t=1.0, value=None), dict(t=1.0, value="one"),
      dict(t=1.0, value=1.0, unit=None), dict(t=1.0, value=MISSING)]),
    (make_setpoint, Setpoint,
     [dict(t=1.0, variable="depth", value=10.0, source="decision", behaviour="hold-depth"),
      dict(t=1.0, variable="heading", value=math.nan), dict(t=1.0, variable="speed", value=math.inf),
      dict(t=math.nan, variable="depth", value=1.0), dict(t=1.0, variable="depth", value=2)],
     [dict(t=1.0, variable="", value=1.0), dict(t=1.0, variable="depth", value=None),
      dict(t=1.0, variable=None, value=1.0), dict(t=1.0, variable="depth", value=MISSING)]),
    (make_prediction, Prediction,
     [dict(t=1.0, behaviour="hold-depth", kind="depth", field="depth", value=2.0, t_for=1.25, tolerance=0.5),
      dict(t=1.0, behaviour="b", kind="k", field="f", value=1, t_for=2, tolerance=1)],
     [dict(t=1.0, behaviour="b", kind="k", field="f", value=1.0, t_for=1.0, tolerance=0.0),
      dict(t=1.0, behaviour="b", kind="k", field="f", value=1.0, t_for=1.0, tolerance=-1.0),
      dict(t=1.0, behaviour="b", kind="k", field="f", value=1.0, t_for=1.0, tolerance=math.inf),
      dict(t=1.0, behaviour="b", kind="k", field="f", value=math.nan, t_for=1.0, tolerance=1.0),
      dict(t=1.0, behaviour="b", kind="k", field="f", value=1.0, t_for=math.inf, tolerance=1.0),
      dict(t=1.0, behaviour=None, kind="k", field="f", value=1.0, t_for=1.0, tolerance=1.0)]),
    (make_truth, Truth,
     [dict(t=1.0, eta=ETA, nu=NU, state={"n_rpm": 1500.0}), dict(t=0.0, eta=(0.0,) * 6, nu=(-0.0,) * 6, state={}),
      dict(t=0.0, eta=(0, 0, 0, 0, 0, 0), nu=list(NU), state={"attached": 1})],
     [dict(t=0.0, eta=(0.0,) * 5, nu=NU, state={}), dict(t=0.0, eta=ETA, nu=(0.0,) * 7, state={}),
      dict(t=0.0, eta=ETA, nu=(0.0,) * 5 + (math.nan,), state={}), dict(t=0.0, eta=ETA, nu=NU, state={"x": math.inf}),
      dict(t=0.0, eta=ETA, nu=NU, state={"x": "y"}), dict(t=0.0, eta=ETA, nu=NU, state=None)]),
    (make_imu_sample, ImuSample,
     [dict(t=1.0, attitude=V, angular_rate=V, specific_force=(0.0, 0.0, -9.8)),
      dict(t=0.0, attitude=V, angular_rate=(1e300, -1e-300, 0.0), specific_force=V),
      dict(t=1, attitude=V, angular_rate=V, specific_force=V),
      dict(t=1.0, attitude=[0.1, 0.2, 0.3], angular_rate=V, specific_force=V),
      dict(t=1.0, attitude=(1, 2, 3), angular_rate=V, specific_force=V),
      dict(t=np.float64(1.5), attitude=V, angular_rate=(np.float64(0.5), 0.0, 0.0), specific_force=V)],
     [dict(t=math.nan, attitude=V, angular_rate=V, specific_force=V),
      dict(t=1.0, attitude=(0.0, math.inf, 0.0), angular_rate=V, specific_force=V),
      dict(t=1.0, attitude=V, angular_rate=(0.0, 0.0, -math.inf), specific_force=V),
      dict(t=1.0, attitude=V, angular_rate=V, specific_force=(math.nan, 0.0, 0.0)),
      dict(t=1.0, attitude=(0.0, 0.0), angular_rate=V, specific_force=V),
      dict(t=1.0, attitude=V, angular_rate=V + (0.0,), specific_force=V),
      dict(t=1.0, attitude=None, angular_rate=V, specific_force=V),
      dict(t=1.0, attitude=V, angular_rate=V, specific_force="abc")]),
    (make_pressure_sample, PressureSample,
     [dict(t=1.0, pressure=101325.0), dict(t=0.0, pressure=-0.0), dict(t=2, pressure=101325),
      dict(t=1.0, pressure=np.float64(1e5))],
     [dict(t=1.0, pressure=math.nan), dict(t=1.0, pressure=math.inf), dict(t=math.inf, pressure=1.0),
      dict(t=1.0, pressure=None), dict(t=1.0, pressure="x"), dict(t=1.0, pressure=MISSING)]),
    (make_dvl_sample, DvlSample,
     [dict(t=1.0, bottom_lock=False), dict(t=1.0, bottom_lock=True, velocity=V, altitude=12.5),
      dict(t=1.0, bottom_lock=True, velocity=V), dict(t=1.0, bottom_lock=False, altitude=3.0),
      dict(t=1.0, bottom_lock=True, velocity=[0.1, 0.2, 0.3], altitude=12), dict(t=1.0, bottom_lock=1, velocity=V)],
     [dict(t=1.0, bottom_lock=True, altitude=12.5), dict(t=1.0, bottom_lock=False, velocity=V, altitude=12.5),
      dict(t=1.0, bottom_lock=True, velocity=(math.nan, 0.0, 0.0), altitude=1.0),
      dict(t=1.0, bottom_lock=True, velocity=V, altitude=math.inf), dict(t=math.nan, bottom_lock=False),
      dict(t=1.0, bottom_lock=True, velocity=(0.0, 0.0)), dict(t=1.0, bottom_lock="maybe")]),
    (make_sonar_sample, SonarSample,
     [dict(t=1.0), dict(t=1.0, range=4.25), dict(t=1.0, range=0.0), dict(t=1.0, range=-0.0), dict(t=1.0, range=4),
      dict(t=1.0, range=np.float64(2.0))],
     [dict(t=1.0, range=-0.1), dict(t=1.0, range=math.nan), dict(t=1.0, range=math.inf), dict(t=math.nan),
      dict(t=1.0, range=-math.inf), dict(t=MISSING)]),
    (make_encoder_sample, EncoderSample,
     [dict(t=1.0, left_ticks=10, right_ticks=-11, left_speed=0.5, right_speed=-0.5, counts_per_rev=4096),
      dict(t=1.0, left_ticks=0, right_ticks=0, left_speed=-0.0, right_speed=0.0, counts_per_rev=1),
      dict(t=1.0, left_ticks=np.int64(3), right_ticks=0, left_speed=0.5, right_speed=0.5, counts_per_rev=8),
      dict(t=1.0, left_ticks=1, right_ticks=2, left_speed=1, right_speed=2, counts_per_rev=8)],
     [dict(t=1.0, left_ticks=1, right_ticks=2, left_speed=math.nan, right_speed=0.0, counts_per_rev=8),
      dict(t=1.0, left_ticks=1, right_ticks=2, left_speed=0.0, right_speed=math.inf, counts_per_rev=8),
      dict(t=1.0, left_ticks=1, right_ticks=2, left_speed=0.0, right_speed=0.0, counts_per_rev=0),
      dict(t=1.0, left_ticks=1, right_ticks=2, left_speed=0.0, right_speed=0.0, counts_per_rev=-4),
      dict(t=1.0, left_ticks=1.5, right_ticks=2, left_speed=0.0, right_speed=0.0, counts_per_rev=8)]),
    (make_battery_sample, BatterySample,
     [dict(t=1.0, voltage=16.4, current=3.7, soc=0.5), dict(t=1.0, voltage=16.4, current=-0.0, soc=0.0),
      dict(t=1.0, voltage=16.4, current=3.7, soc=1.0), dict(t=1.0, voltage=16, current=3, soc=1)],
     [dict(t=1.0, voltage=16.4, current=3.7, soc=1.0000001), dict(t=1.0, voltage=16.4, current=3.7, soc=-1e-9),
      dict(t=1.0, voltage=16.4, current=3.7, soc=math.nan), dict(t=1.0, voltage=math.inf, current=3.7, soc=0.5),
      dict(t=1.0, voltage=16.4, current=math.nan, soc=0.5)]),
    (make_leak_sample, LeakSample,
     [dict(t=1.0, detected=False, probe_voltage=0.01), dict(t=1.0, detected=True, probe_voltage=3.3),
      dict(t=1.0, detected=1, probe_voltage=3.3), dict(t=1.0, detected=False, probe_voltage=0)],
     [dict(t=1.0, detected=False, probe_voltage=math.nan), dict(t=1.0, detected=True, probe_voltage=-math.inf),
      dict(t=math.nan, detected=False, probe_voltage=0.0), dict(t=1.0, detected="maybe", probe_voltage=0.0)]),
    (make_internal_pressure_sample, InternalPressureSample,
     [dict(t=1.0, pressure=101325.0), dict(t=1.0, pressure=1e5), dict(t=1, pressure=101325)],
     [dict(t=1.0, pressure=math.nan), dict(t=math.inf, pressure=1e5), dict(t=1.0, pressure=None)]),
    (make_ins_sample, InsSample,
     [dict(t=1.0, position=V, velocity=V, attitude=V, angular_rate=V, position_std=0.5),
      dict(t=0.0, position=(1e300, -1e-300, 0.0), velocity=V, attitude=V, angular_rate=V, position_std=0.0),
      dict(t=1.0, position=V, velocity=V, attitude=V, angular_rate=V, position_std=-0.0),
      dict(t=1, position=V, velocity=V, attitude=V, angular_rate=V, position_std=1),
      dict(t=1.0, position=[1.0, 2.0, 3.0], velocity=V, attitude=(1, 2, 3), angular_rate=V, position_std=0.5),
      dict(t=np.float64(2.0), position=V, velocity=V, attitude=V, angular_rate=V, position_std=np.float64(0.1))],
     [dict(t=math.nan, position=V, velocity=V, attitude=V, angular_rate=V, position_std=0.5),
      dict(t=1.0, position=(0.0, math.inf, 0.0), velocity=V, attitude=V, angular_rate=V, position_std=0.5),
      dict(t=1.0, position=V, velocity=(math.nan,) * 3, attitude=V, angular_rate=V, position_std=0.5),
      dict(t=1.0, position=V, velocity=V, attitude=(0.0, 0.0, -math.inf), angular_rate=V, position_std=0.5),
      dict(t=1.0, position=V, velocity=V, attitude=V, angular_rate=(0.0, 0.0), position_std=0.5),
      dict(t=1.0, position=V, velocity=V, attitude=V, angular_rate=V, position_std=-0.1),
      dict(t=1.0, position=V, velocity=V, attitude=V, angular_rate=V, position_std=math.nan),
      dict(t=1.0, position=V, velocity=V, attitude=V, angular_rate=V, position_std=math.inf),
      dict(t=1.0, position=None, velocity=V, attitude=V, angular_rate=V, position_std=0.5),
      dict(t=1.0, position=V, velocity=V, attitude=V, angular_rate=V, position_std=None)]),
]
IDS = [model.__name__ for _, model, _, _ in TABLE]


def _given(kw: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in kw.items() if v is not MISSING}


def _data(builder: Any, kw: dict[str, Any]) -> dict[str, Any]:
    """The dict ``model_validate`` gets for the builder's arguments ``kw``: every argument as the builder passes
    it on, its defaults included (a MISSING one left out)."""
    given = _given(kw)
    params = inspect.signature(builder).parameters
    return {name: given[name] if name in given else p.default for name, p in params.items()
            if name in given or p.default is not inspect.Parameter.empty}


@pytest.mark.parametrize("builder,model,good,bad", TABLE, ids=IDS)
def test_a_builders_arguments_are_its_models_fields(builder: Any, model: type, good: list, bad: list) -> None:
    assert set(inspect.signature(builder).parameters) == set(model.model_fields)


@pytest.mark.parametrize("builder,model,good,bad", TABLE, ids=IDS)
def test_a_builder_builds_what_model_validate_builds(builder: Any, model: type, good: list, bad: list) -> None:
    for kw in good:
        built, validated = builder(**kw), model.model_validate(_data(builder, kw))
        assert type(built) is model, kw
        assert built == validated and bits(dict(built)) == bits(dict(validated)), kw
        assert list(dict(built)) == list(model.model_fields)  # the field order, the order of the JSON
        assert built.model_dump_json() == validated.model_dump_json()
        assert built.model_fields_set == validated.model_fields_set == set(model.model_fields)
        json = built.model_dump_json()
        if "NaN" not in json and "Infinity" not in json:
            assert model.model_validate_json(json) == built
        with pytest.raises(ValidationError):
            setattr(built, next(iter(model.model_fields)), 2.0)  # frozen, like any message


@pytest.mark.parametrize("builder,model,good,bad", TABLE, ids=IDS)
def test_a_builder_refuses_what_model_validate_refuses(builder: Any, model: type, good: list, bad: list) -> None:
    for kw in bad:
        with pytest.raises(ValidationError) as validated:
            model.model_validate(_data(builder, kw))
        given = _given(kw)
        if len(given) < len(kw):  # a field left out: the builder's signature refuses the call
            with pytest.raises(TypeError, match="missing"):
                builder(**given)
            continue
        with pytest.raises(ValidationError) as built:
            builder(**given)
        assert refusal(built.value) == refusal(validated.value), kw


def test_the_mutable_arguments_are_copied_so_a_producer_cannot_change_a_published_message() -> None:
    value, state = {"x": 1.0}, {"x": 1.0}
    rep = make_representation("k", "s", 0.0, 0, value, 0.5, CTX)
    truth = make_truth(0.0, (0.0,) * 6, (0.0,) * 6, state)
    value["x"] = state["x"] = 2.0
    assert rep.value == {"x": 1.0} and truth.state == {"x": 1.0}


def test_a_scalar_sample_refuses_a_non_finite_value() -> None:
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(ValidationError, match="finite number"):
            ScalarSample(t=0.0, value=bad)
    assert ScalarSample(t=0.0, value=1.5, unit="m").value == 1.5


_PRIVATE_WRITE = re.compile(r"__pydantic_(fields_set|extra|private)__\"?\]?\s*(=|\.__set__)|"
                            r"object\.__setattr__|BaseModel\.__dict__\[|\.__dict__\s*=|__dict__\[[^]]+\]\s*=")


def test_no_module_writes_pydantics_private_fields() -> None:
    """Every message is built through pydantic's public constructors (validation or ``model_construct``)."""
    found = []
    for package in ("eaauvs", "agents", "vehicles"):
        for path in sorted((REPO / package).rglob("*.py")):
            for n, line in enumerate(path.read_text().splitlines(), 1):
                if _PRIVATE_WRITE.search(line):
                    found.append(f"{Path(path).relative_to(REPO)}:{n}: {line.strip()}")
    assert not found, "\n".join(found)
