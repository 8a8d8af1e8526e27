"""make_representation: its fast path builds exactly what pydantic builds, and refuses what pydantic refuses."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from eaauvs._messages import AcquisitionContext, Representation, make_context, make_representation

CTX = AcquisitionContext(stamp=1.5, position=(1.0, 2.0, 3.0), attitude=(0.1, 0.2, 0.3))

GOOD = [
    ("navigation", "navigation", 1.5, 3, {"x": 1.0, "y": -2.5, "n": 4, "mode": "dr", "locked": True, "q": None},
     0.9, CTX, True, ""),
    ("depth", "depth-from-pressure", 0.0, 0, {}, 0.0, CTX, False, "stuck"),
    ("range", "sonar", 2.0, 7, {"range": 1e300}, 1.0, CTX, True, ""),
    # not plain: pydantic converts (numpy float, tuple to list, int confidence) and the result must be its
    ("attitude", "ahrs", 1.0, 1, {"phi": np.float64(0.25)}, 0.5, CTX, True, ""),
    ("track", "obstacle", 1.0, 1, {"points": [1.0, 2], "nested": {"a": 1.0}}, 1, CTX, True, ""),
]

BAD = [
    ("nan value", ("depth", "d", 1.0, 0, {"depth": math.nan}, 0.5, CTX, True, "")),
    ("inf value", ("depth", "d", 1.0, 0, {"depth": math.inf}, 0.5, CTX, True, "")),
    ("confidence above 1", ("depth", "d", 1.0, 0, {"depth": 1.0}, 1.5, CTX, True, "")),
    ("NaN confidence", ("depth", "d", 1.0, 0, {"depth": 1.0}, math.nan, CTX, True, "")),
    ("empty kind", ("", "d", 1.0, 0, {"depth": 1.0}, 0.5, CTX, True, "")),
    ("negative seq", ("depth", "d", 1.0, -1, {"depth": 1.0}, 0.5, CTX, True, "")),
    ("NaN stamp", ("depth", "d", math.nan, 0, {"depth": 1.0}, 0.5, CTX, True, "")),
]

FIELDS = ("kind", "source", "stamp", "seq", "value", "confidence", "context", "valid", "reason")


@pytest.mark.parametrize("args", GOOD, ids=[a[0] for a in GOOD])
def test_fast_and_validated_representations_are_the_same(args: tuple) -> None:
    fast = make_representation(*args)
    slow = Representation(**dict(zip(FIELDS, args)))
    assert fast == slow
    assert fast.model_dump_json() == slow.model_dump_json()
    assert fast.model_dump() == slow.model_dump()
    assert fast.model_fields_set == slow.model_fields_set
    assert type(fast.value["phi"]) is float if "phi" in fast.value else True
    with pytest.raises(ValidationError):
        fast.confidence = 0.1  # type: ignore[misc]  # frozen, like any message


def test_the_value_is_copied_so_the_producer_cannot_change_a_published_representation() -> None:
    value = {"x": 1.0}
    rep = make_representation("k", "s", 0.0, 0, value, 0.5, CTX)
    value["x"] = 2.0
    assert rep.value == {"x": 1.0}


@pytest.mark.parametrize("why,args", BAD, ids=[b[0] for b in BAD])
def test_what_pydantic_refuses_is_refused(why: str, args: tuple) -> None:
    with pytest.raises(ValidationError):
        make_representation(*args)


CONTEXTS = [
    dict(stamp=1.0),
    dict(stamp=2.5, position=(1.0, -2.0, 3.0), depth=3.0, attitude=(0.1, 0.2, -3.1), altitude=12.0),
    dict(stamp=0.0, position=(1, 2, 3)),  # ints: pydantic converts them
    dict(stamp=0.0, attitude=[0.1, 0.2, 0.3]),  # a list: pydantic converts it
    dict(stamp=0.0, depth=np.float64(2.0)),
]


@pytest.mark.parametrize("kw", CONTEXTS)
def test_fast_and_validated_contexts_are_the_same(kw: dict) -> None:
    fast, slow = make_context(**kw), AcquisitionContext(**kw)
    assert fast == slow and fast.model_dump_json() == slow.model_dump_json()
    assert fast.model_fields_set == slow.model_fields_set | set(AcquisitionContext.model_fields)


@pytest.mark.parametrize("kw", [dict(stamp=math.nan), dict(stamp=0.0, depth=math.inf),
                                dict(stamp=0.0, position=(0.0, math.nan, 0.0)), dict(stamp=0.0, attitude=(0.0, 1.0))])
def test_contexts_pydantic_refuses_are_refused(kw: dict) -> None:
    with pytest.raises(ValidationError):
        make_context(**kw)


# -- make_command, make_setpoint, make_truth: the same results and refusals as pydantic's constructors ------------

from eaauvs._messages import (ActuatorCommand, Prediction, Setpoint, Truth, make_command, make_prediction,  # noqa: E402
                             make_setpoint, make_truth)

COMMANDS = [dict(t=1.0, value=-0.25, source="autopilot"), dict(t=0.0, value=1500.0, source="a", unit="rpm"),
            dict(t=2.0, value=3, source="a"), dict(t=2.0, value=np.float64(0.5))]  # int, numpy: pydantic converts
SETPOINTS = [dict(t=1.0, variable="depth", value=10.0, source="decision", behaviour="hold-depth"),
             dict(t=1.0, variable="heading", value=math.nan), dict(t=1.0, variable="speed", value=math.inf),
             dict(t=1.0, variable="depth", value=2)]
TRUTHS = [dict(t=1.0, eta=(1.0, 2.0, 3.0, 0.1, 0.2, 0.3), nu=(1.0, 0.0, 0.0, 0.0, 0.0, 0.01),
               state={"n_rpm": 1500.0}),
          dict(t=0.0, eta=(0.0,) * 6, nu=(0.0,) * 6, state={}),
          dict(t=0.0, eta=(0, 0, 0, 0, 0, 0), nu=(0.0,) * 6, state={"attached": 1})]  # ints: converted


PREDICTIONS = [dict(t=1.0, behaviour="hold-depth", kind="depth", field="depth", value=2.0, t_for=1.25, tolerance=0.5),
               dict(t=1.0, behaviour="b", kind="k", field="f", value=1, t_for=2, tolerance=1)]  # ints: converted


@pytest.mark.parametrize("make,cls,kw", [(make_command, ActuatorCommand, k) for k in COMMANDS]
                         + [(make_prediction, Prediction, k) for k in PREDICTIONS]
                         + [(make_setpoint, Setpoint, k) for k in SETPOINTS]
                         + [(make_truth, Truth, k) for k in TRUTHS])
def test_fast_commands_setpoints_and_truths_are_pydantics(make, cls, kw) -> None:
    fast, slow = make(**kw), cls(**kw)
    assert type(fast) is cls
    assert fast.model_dump_json() == slow.model_dump_json()
    assert fast.model_fields_set <= set(cls.model_fields) and fast.model_fields_set >= slow.model_fields_set
    if not any(isinstance(v, float) and not math.isfinite(v) for v in kw.values()):
        assert fast == slow


@pytest.mark.parametrize("make,kw", [
    (make_command, dict(t=1.0, value=math.nan)), (make_command, dict(t=math.inf, value=0.0)),
    (make_setpoint, dict(t=1.0, variable="", value=1.0)),
    (make_prediction, dict(t=1.0, behaviour="b", kind="k", field="f", value=1.0, t_for=1.0, tolerance=0.0)),
    (make_prediction, dict(t=1.0, behaviour="b", kind="k", field="f", value=math.nan, t_for=1.0, tolerance=1.0)),
    (make_truth, dict(t=0.0, eta=(0.0,) * 5, nu=(0.0,) * 6, state={})),
    (make_truth, dict(t=0.0, eta=(0.0,) * 6, nu=(0.0,) * 5 + (math.nan,), state={})),
    (make_truth, dict(t=0.0, eta=(0.0,) * 6, nu=(0.0,) * 6, state={"x": math.inf})),
])
def test_fast_constructors_refuse_what_pydantic_refuses(make, kw) -> None:
    with pytest.raises(ValidationError):
        make(**kw)


def test_a_truths_state_is_copied() -> None:
    state = {"x": 1.0}
    truth = make_truth(0.0, (0.0,) * 6, (0.0,) * 6, state)
    state["x"] = 2.0
    assert truth.state == {"x": 1.0}
