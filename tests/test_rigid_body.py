"""The rigid-body hub, kinematics and environment: properties from the equations, asserted as numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from eaauvs._environment import Environment, PlateHull, seawater_density
from vehicles.forces import Damping, Restoring
from eaauvs.kinematics import euler_rate_matrix, euler_to_quat, quat_to_euler, quat_to_rotation
from eaauvs._rigid_body import RigidBody, initial_state


def body(r_g=(0.01, -0.005, 0.02)) -> RigidBody:
    """An asymmetric body: CG off all axes, products of inertia, coupled added mass."""
    i_g = np.array([[0.2, -0.01, 0.02], [-0.01, 3.4, 0.03], [0.02, 0.03, 3.5]])
    ma = np.diag([0.9, 35.0, 35.0, 0.05, 4.9, 4.9])
    ma[1, 5] = ma[5, 1] = 1.9  # Y_rdot = N_vdot
    ma[2, 4] = ma[4, 2] = -1.9  # Z_qdot = M_wdot
    return RigidBody(30.5, r_g, i_g, ma)


def run(b: RigidBody, x: np.ndarray, contributors, seconds: float, h: float = 0.01, env=None):
    env = env or Environment()
    t = 0.0
    for _ in range(round(seconds / h)):
        x = b.rk4(t, x, h, {}, env, contributors, {})
        t += h
    return x


def test_mass_matrix_is_symmetric_positive_definite():
    b = body()
    assert np.allclose(b.M, b.M.T, atol=1e-12)
    assert np.min(np.linalg.eigvalsh(b.M)) > 0
    assert b.m_rb[0, 4] == pytest.approx(b.m * 0.02) and b.m_rb[1, 3] == pytest.approx(-b.m * 0.02)
    with pytest.raises(ValueError, match="symmetric"):
        RigidBody(1.0, (0, 0, 0), np.eye(3), np.triu(np.ones((6, 6))))


def test_kinetic_energy_is_conserved_without_damping_or_forces():
    """nu' C(nu) nu = 0 for C_RB + C_A, so T = 1/2 nu' M nu is a first integral."""
    b = body()
    x = initial_state(nu=(1.2, -0.3, 0.2, 0.4, -0.6, 0.5))
    t0 = b.kinetic_energy(x[7:13])
    x1 = run(b, x, [], 100.0, h=0.005)
    assert b.kinetic_energy(x1[7:13]) == pytest.approx(t0, rel=1e-6)
    assert np.linalg.norm(x1[3:7]) == pytest.approx(1.0, abs=1e-12)


def test_neutrally_buoyant_body_at_rest_stays_at_rest():
    b = body(r_g=(0.0, 0.0, 0.02))
    contributors = [Restoring(b.m, b.r_g, (0, 0, 0)), Damping([1] * 6, [1] * 6)]
    x = initial_state(position=(3.0, -2.0, 10.0), euler=(0, 0, 0.7))
    x1 = run(b, x, contributors, 100.0)
    assert np.max(np.abs(x1 - x)) < 1e-12


def test_a_body_in_a_current_drifts_with_the_water():
    b = body(r_g=(0.0, 0.0, 0.02))
    env = Environment(current_speed=0.5, current_direction=math.radians(30))
    x = run(b, initial_state(), [Restoring(b.m, b.r_g, (0, 0, 0)), Damping([10] * 6, [20] * 6)], 200.0, env=env)
    ned = quat_to_rotation(x[3:7]) @ x[7:10]
    assert ned == pytest.approx([0.5 * math.cos(math.radians(30)), 0.5 * math.sin(math.radians(30)), 0.0], abs=1e-6)


def test_quaternion_euler_round_trip_and_no_singularity_at_90_deg():
    for phi, theta, psi in [(0.1, -0.4, 2.0), (-1.0, 1.2, -3.0), (0.0, math.pi / 2, 0.3)]:
        q = euler_to_quat(phi, theta, psi)
        assert np.linalg.norm(q) == pytest.approx(1.0)
        e = quat_to_euler(q)
        if abs(theta) < 1.5:
            assert e == pytest.approx([phi, theta, psi], abs=1e-12)
        else:
            assert e[1] == pytest.approx(theta, abs=1e-7)
    # pitching through the vertical on the quaternion is smooth
    b = body(r_g=(0, 0, 0))
    x = run(b, initial_state(nu=(0, 0, 0, 0, 1.0, 0)), [], 3.0, h=0.001)
    assert np.all(np.isfinite(x))
    with pytest.raises(ValueError, match="singular at theta"):
        euler_rate_matrix(0.0, math.pi / 2)


def test_rotation_matches_the_seed_j1_matrix():
    phi, theta, psi = 0.3, -0.2, 1.1
    c, s = math.cos, math.sin
    j1 = np.array([
        [c(psi) * c(theta), -s(psi) * c(phi) + c(psi) * s(theta) * s(phi), s(psi) * s(phi) + c(psi) * c(phi) * s(theta)],
        [s(psi) * c(theta), c(psi) * c(phi) + s(phi) * s(theta) * s(psi), -c(psi) * s(phi) + s(theta) * s(psi) * c(phi)],
        [-s(theta), c(theta) * s(phi), c(theta) * c(phi)],
    ])
    assert quat_to_rotation(euler_to_quat(phi, theta, psi)) == pytest.approx(j1, abs=1e-12)


def test_seawater_density_eos80_check_values():
    # UNESCO (1981/1983) check values
    assert seawater_density(35, 25, 0) == pytest.approx(1023.343, abs=5e-4)
    assert seawater_density(35, 25, 1000) == pytest.approx(1062.538, abs=5e-4)
    assert seawater_density(0, 5, 0) == pytest.approx(999.96675, abs=5e-5)
    assert seawater_density(0, 5, 1000) == pytest.approx(1044.12802, abs=5e-5)
    env = Environment(salinity_psu=35, temperature_c=10)
    assert env.density(1000.0) > env.density(0.0) == pytest.approx(seawater_density(35, 10, 0))


def test_disturbance_is_reproducible_and_held_per_sample():
    a = Environment(disturbance_amplitude=2.0, disturbance_noise_std=1.0, rng=np.random.default_rng(4))
    b = Environment(disturbance_amplitude=2.0, disturbance_noise_std=1.0, rng=np.random.default_rng(4))
    ts = np.linspace(0, 20, 2001)
    va = [a.disturbance(t) for t in ts]
    assert va == [b.disturbance(t) for t in ts]
    assert a.disturbance(5.01) - 2.0 * math.sin(2 * math.pi * 0.1 * 5.01) == pytest.approx(
        a.disturbance(5.05) - 2.0 * math.sin(2 * math.pi * 0.1 * 5.05))
    noise = np.array(va) - 2.0 * np.sin(2 * math.pi * 0.1 * ts)
    assert np.std(noise) == pytest.approx(1.0, rel=0.25)


def test_plate_hull_geometry():
    wall = PlateHull(math.pi / 2, (2.0, 0.0, 0.0))
    assert wall.normal() == pytest.approx([-1.0, 0.0, 0.0], abs=1e-15)
    assert wall.distance(np.array([1.5, 3.0, -4.0])) == pytest.approx(0.5)
    floor = PlateHull(0.0, (0.0, 0.0, 20.0))
    assert floor.distance(np.array([0.0, 0.0, 19.0])) == pytest.approx(1.0)
