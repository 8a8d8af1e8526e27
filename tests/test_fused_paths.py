"""A fused vehicle given a contributor its kernel does not know says so once and runs the composed path.

The torpedo, the REMUS 100 and the Searazor alike: their bodies integrate their own contributors with the
hub's RK4 compiled for a fused derivative; a list with another contributor (a plug-in's added drag, a
tether) is integrated contributor by contributor instead, with one warning on the ``eaauvs.plant`` logger
naming the vehicle and the contributor, and the added force acts.
"""

from __future__ import annotations

import logging

import numpy as np
import pytest

from eaauvs._environment import Environment
from eaauvs._rigid_body import Contributor, RigidBody, initial_state
from vehicles.remus100 import Remus100Params, build_remus100, fossen_environment
from vehicles.searazor import WALL, SearazorParams, build_searazor, prime, searazor_initial_state
from vehicles.torpedo import build_torpedo


class Tether(Contributor):
    """A constant pull aft and down, body frame: a contributor no fused kernel knows."""

    name = "tether"

    def force(self, state, inputs, env) -> np.ndarray:
        return np.array((-4.0, 0.0, 3.0, 0.0, 0.5, 0.0))


def declined(caplog: pytest.LogCaptureFixture) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.name == "eaauvs.plant" and r.levelno == logging.WARNING]


def assert_said_once(caplog: pytest.LogCaptureFixture, vehicle: str) -> None:
    said = declined(caplog)
    assert len(said) == 1, said
    assert said[0].startswith(f"{vehicle}: ") and "'tether' (Tether)" in said[0] and "composed path" in said[0]


def test_the_torpedo_with_an_unknown_contributor_says_so_once_and_runs_composed(caplog):
    caplog.set_level(logging.WARNING, logger="eaauvs.plant")
    body, contributors, env = build_torpedo(env=Environment(current_speed=0.2, current_direction=1.0))
    parts = [*contributors, Tether()]
    x = initial_state(position=(0, 0, 5), nu=(1.4, 0.0, 0.05, 0.0, 0.02, 0.03))
    u = {"n_rpm": 1400.0, "rudder_rad": 0.1, "stern_plane_rad": -0.05}
    assert body.integrate_tick(0.0, x, 0.005, 2, u, env, parts, {}) is None  # the plant runs its step loop
    for k in range(3):
        y = body.rk4(0.005 * k, x, 0.005, u, env, parts, {})
        assert np.array_equal(y, RigidBody.rk4(body, 0.005 * k, x, 0.005, u, env, parts, {}))
    assert_said_once(caplog, "torpedo")
    own = body.rk4(0.0, x, 0.005, u, env, contributors, {})  # its own list: the fused step, and no word
    assert abs(y[7] - own[7]) > 1e-5  # the tether acts
    assert len(declined(caplog)) == 1


def test_the_remus100_with_an_unknown_contributor_says_so_once_and_runs_composed(caplog):
    caplog.set_level(logging.WARNING, logger="eaauvs.plant")
    env = fossen_environment(0.3, 1.0)
    body, contributors = build_remus100(Remus100Params(), env)
    plain, plain_parts = build_remus100(Remus100Params(fused=False), env)
    x = body.initial_state((0, 0, 5), nu=(1.5, 0, 0, 0, 0, 0))
    u = {"rudder_rad": 0.17, "stern_plane_rad": 0.0, "n_rpm": 1525.0}
    parts = [*contributors, Tether()]
    for step in ("rk4", "semi_implicit_euler"):
        y = getattr(body, step)(0.0, x, 0.02, u, env, parts, {})
        assert np.array_equal(y, getattr(plain, step)(0.0, x, 0.02, u, env, [*plain_parts, Tether()], {}))
    assert_said_once(caplog, "remus100")
    # a body fused for such a list (which it used to refuse) takes the composed path, said once too
    caplog.clear()
    other, other_parts = build_remus100(Remus100Params(fused=False), env)
    assert other.fuse([*other_parts, Tether()]) is False
    assert not other._fusable([*other_parts, Tether()])
    assert_said_once(caplog, "remus100")


def test_the_searazor_with_an_unknown_contributor_says_so_once_and_runs_composed(caplog):
    caplog.set_level(logging.WARNING, logger="eaauvs.plant")
    env = Environment(hull=WALL)
    p = SearazorParams()
    body, contributors = build_searazor(p, env)
    parts = [*contributors, Tether()]
    x = searazor_initial_state(p, env)
    u = {"wheel_left_torque_nm": 0.5, "wheel_right_torque_nm": 0.3, "thruster_angle_rad": 0.2}
    prime(body, parts, x, u, env)
    assert body.integrate_tick(0.0, x, 0.002, 5, u, env, parts, {}) is None  # the plant runs its step loop
    for k in range(3):
        y = body.rk4(0.002 * k, x, 0.002, u, env, parts, {})
        assert np.array_equal(y, RigidBody.rk4(body, 0.002 * k, x, 0.002, u, env, parts, {}))
    assert_said_once(caplog, "searazor")
    # fused for such a list (which it used to refuse): the composed path, said once
    caplog.clear()
    other, other_parts = build_searazor(SearazorParams(fused=False), env)
    assert other.fuse([*other_parts, Tether()]) is False
    assert_said_once(caplog, "searazor")
