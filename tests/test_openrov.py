"""OpenROV: thrust allocation over three thrusters, and the plant's response to allocated demands."""

from __future__ import annotations

import math

import numpy as np
import pytest

from eaauvs import ThrustAllocator
from eaauvs._environment import Environment
from vehicles.openrov import OpenROVParams, build_openrov
from eaauvs._rigid_body import initial_state


def simulate(inputs: dict[str, float], seconds: float, env: Environment | None = None, h: float = 0.01):
    p = OpenROVParams()
    env = env or Environment()
    body, contributors = build_openrov(p, env)
    x, t = initial_state(position=(0, 0, 5)), 0.0
    for _ in range(round(seconds / h)):
        x = body.rk4(t, x, h, inputs, env, contributors, {})
        t += h
        s = body.state(t, x, env, {})
        for c in contributors:
            c.advance(h, s, inputs, env)
    return x, contributors[-1]


def test_allocation_is_exact_inside_the_limits_and_best_effort_outside():
    d = 0.09
    alloc = ThrustAllocator(np.array([[1, 1, 0], [0, 0, 1], [d, -d, 0]]), [-5.4] * 3, [9.0] * 3)
    a = alloc.allocate([6.0, -2.0, 0.18])
    assert a.achieved == pytest.approx([6.0, -2.0, 0.18]) and not a.saturated
    assert a.forces == pytest.approx([4.0, 2.0, -2.0])
    a = alloc.allocate([30.0, 0.0, 0.0])  # more surge than two thrusters give
    assert a.saturated and a.forces == pytest.approx([9.0, 9.0, 0.0]) and a.achieved[0] == pytest.approx(18.0)
    with pytest.raises(ValueError, match="rank deficient"):
        ThrustAllocator(np.array([[1, 1], [1, 1]]), [0, 0], [1, 1])


def test_full_surge_reaches_the_speed_where_thrust_equals_drag():
    p = OpenROVParams()
    x, thrusters = simulate({"thrust": 18.0}, 40.0)
    u = x[7]
    xl, xq = p.linear_damping[0], p.quadratic_damping[0]
    expected = (-xl + math.sqrt(xl * xl + 4 * xq * 18.0)) / (2 * xq)  # 18 = xl u + xq u^2
    assert u == pytest.approx(expected, rel=1e-3)
    assert 0.8 < u < 1.3  # an OpenROV tops out near 1 m/s
    assert thrusters.internal()["thruster_port_n"] == pytest.approx(9.0, rel=1e-6)


def test_yaw_demand_turns_and_heave_demand_dives():
    x, _ = simulate({"yaw": 0.3, "heave": 2.0}, 10.0)
    s = Environment()
    assert x[12] > 0.1  # r > 0: turning to starboard
    assert x[2] > 5.5  # deeper than the start at 5 m
    assert abs(x[8]) < 1e-9  # no sway demand, none produced
    assert s.rho > 1000
