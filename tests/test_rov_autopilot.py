"""The ROV autopilot on the OpenROV plant: depth, heading, speed, station keeping in a current, allocation.

Real runtime, real plant (``thruster_inputs: true``: the agent allocates), noisy sensors through
``depth-from-pressure``, ``attitude-from-imu``, ``velocity-from-dvl`` (the plant's optional DVL,
enabled here, over a 20 m bottom) and ``navigation``; setpoints from the torpedo tests' scripted source.
Numbers come from truth in the recording.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.action.rov_autopilot import PositionLaw, WrenchAllocator

from test_torpedo_autopilot import events_of, settling_time, simulate

PERCEPTION = [{"type": "depth-from-pressure"}, {"type": "attitude-from-imu"}, {"type": "velocity-from-dvl"},
              {"type": "navigation"}]
SEA = {"bottom_depth": 20.0}


def rov(thruster_inputs: bool = True, **initial) -> dict:
    return {"type": "openrov", "params": {"thruster_inputs": thruster_inputs, "initial": {"position": [0, 0, 1],
                                                                                          **initial},
                                          "sensors": {"dvl": {"enabled": True}}}}


def autopilot(**params) -> dict:
    return {"type": "rov-autopilot", "name": "autopilot", "params": params}


def script(steps: dict, **end) -> dict:
    return {"type": "scripted-setpoints", "params": {"steps": steps, "end": end}}


@pytest.fixture(scope="module")
def station(tmp_path_factory):
    """Go to (6, 4) m at 3 m depth and hold it in a 0.15 m/s current flowing towards 120 deg."""
    env = {**SEA, "current": {"speed": 0.15, "direction_deg": 120}}
    return simulate(tmp_path_factory.mktemp("station"), rov(),
                    [*PERCEPTION, autopilot(), script({"depth": [(0.0, 3.0)], "north": [(0.0, 6.0)],
                                                       "east": [(0.0, 4.0)]})], 90.0, environment=env)


@pytest.mark.mission
def test_station_keeping_in_a_current(station):
    error = np.hypot(station.eta[:, 0] - 6.0, station.eta[:, 1] - 4.0)
    held = station.t >= 45.0
    print(f"station keeping: max {error[held].max():.3f} m, rms {np.sqrt(np.mean(error[held] ** 2)):.3f} m "
          f"from 45 s; arrived within 1 m at {station.t[np.argmax(error < 1.0)]:.1f} s")
    # the weathervaning law holds the navigation estimate to a few cm; most of what is left is the
    # estimate's own error, about 0.4 m, picked up while accelerating into the transit (the EKF's velocity
    # lags the DVL); the bounds here for the re-aligning law of before were max 1.5 m, rms 1.0 m
    assert error[held].max() < 1.0
    assert np.sqrt(np.mean(error[held] ** 2)) < 0.7
    psi = np.degrees(station.eta[station.t >= 60.0, 5])
    assert np.max(np.abs((psi - 300.0 + 180.0) % 360.0 - 180.0)) < 10.0  # nose into the current (from 300 deg)
    assert np.max(np.abs(station.eta[station.t >= 30.0, 2] - 3.0)) < 0.1
    modes = [e["data"]["mode"] for e in events_of(station, "autopilot.position_mode")]
    assert modes[0] == "hold" and "transit" not in modes  # captured once, never released


@pytest.fixture(scope="module")
def varying(tmp_path_factory):
    """Hold where it starts, at 3 m, in a current towards 300 deg of 0.05-0.25 m/s (period 60 s), starting
    broadside to it (heading 0): no transit, so the navigation estimate stays within a few cm of truth."""
    env = {**SEA, "current": {"speed": 0.15, "direction_deg": 300, "variation_amplitude": 0.1,
                              "variation_period": 60}}
    return simulate(tmp_path_factory.mktemp("varying"), rov(), [*PERCEPTION, autopilot(), script(
        {"depth": [(0.0, 3.0)], "north": [(0.0, 0.0)], "east": [(0.0, 0.0)]})], 150.0, environment=env)


@pytest.mark.mission
def test_station_keeping_in_a_varying_current(varying):
    """The weathervaning hold: nose into the current whatever its speed, the position held from truth."""
    run = varying
    error = np.hypot(run.eta[:, 0], run.eta[:, 1])
    held = run.t >= 40.0
    rms = np.sqrt(np.mean(error[held] ** 2))
    psi = np.degrees(run.eta[:, 5])
    off = np.abs((psi - 120.0 + 180.0) % 360.0 - 180.0)  # from the up-current heading
    print(f"varying current: max {error[held].max():.3f} m, rms {rms:.3f} m from 40 s; heading within "
          f"{off[held].max():.1f} deg of up-current; depth within {np.max(np.abs(run.eta[held, 2] - 3.0)):.3f} m")
    assert error[held].max() < 0.6 and rms < 0.3
    assert off[held].max() < 15.0  # it weathervanes: the heading does not cycle
    assert np.max(np.abs(run.eta[held, 2] - 3.0)) < 0.05
    modes = [e["data"]["mode"] for e in events_of(run, "autopilot.position_mode")]
    assert modes == ["transit", "hold"] or modes == ["hold"]  # captured once, never released


@pytest.mark.mission
def test_thruster_commands_within_limits(station):
    for name in ("thruster_port_n", "thruster_starboard_n", "thruster_vertical_n"):
        values = np.array([c["value"] for c in station.commands[name] if c["source"] == "autopilot"])
        assert values.max() <= 9.0 + 1e-9 and values.min() >= -5.4 - 1e-9, name
        assert values[-1] == 0.0  # the safe state last


@pytest.fixture(scope="module")
def manoeuvre(tmp_path_factory):
    """Depth 2 m, heading 90 deg at 0.4 m/s, then 0 deg at 25 s; once allocated by the agent, once by the plant."""
    steps = {"depth": [(0.0, 2.0)], "heading": [(0.0, math.pi / 2), (25.0, 0.0)], "speed": [(0.0, 0.4)]}
    runs = {}
    for mode in ("thrusters", "wrench"):
        runs[mode] = simulate(tmp_path_factory.mktemp(mode), rov(thruster_inputs=mode == "thrusters"),
                              [*PERCEPTION, autopilot(outputs=mode), script(steps)], 45.0, environment=SEA)
    return runs


@pytest.mark.mission
def test_depth_heading_and_speed(manoeuvre):
    run = manoeuvre["thrusters"]
    z, psi = run.eta[:, 2], np.degrees(run.eta[:, 5])
    depth_settle = settling_time(run.t, z, 2.0, 0.05)
    heading_settle = settling_time(run.t[run.t < 25.0], psi[run.t < 25.0], 90.0, 2.0)
    after = run.t >= 25.0
    turn_settle = settling_time(run.t[after], psi[after], 0.0, 2.0) - 25.0
    print(f"ROV: depth 1 -> 2 m overshoot {z.max() - 2.0:.3f} m, settled (5 cm) {depth_settle:.1f} s; heading "
          f"0 -> 90 deg overshoot {psi[run.t < 25].max() - 90:.2f} deg, settled (2 deg) {heading_settle:.1f} s; "
          f"90 -> 0 deg settled {turn_settle:.1f} s")
    assert z.max() - 2.0 < 0.15 and depth_settle < 30.0
    assert psi[run.t < 25.0].max() - 90.0 < 5.0 and heading_settle < 10.0
    assert psi[after].min() > -5.0 and turn_settle < 10.0
    cruise = (run.t >= 15.0) & (run.t < 25.0)
    assert np.mean(run.nu[cruise, 0]) == pytest.approx(0.4, abs=0.02)


@pytest.mark.mission
def test_allocation_reproduces_the_plant_s_own(manoeuvre):
    """Unsaturated, the agent's thruster forces are the plant's allocation of the same wrench: same motion."""
    a, b = manoeuvre["thrusters"], manoeuvre["wrench"]
    # the heading steps saturate yaw for a second or so, where the two allocations differ (the agent's
    # weights keep yaw, the plant's do not); the paths still agree closely
    print(f"allocation: position differs by {np.max(np.abs(a.eta[:, :3] - b.eta[:, :3])):.3f} m at most")
    assert np.max(np.abs(a.eta[:, :3] - b.eta[:, :3])) < 0.3
    assert np.max(np.abs(np.degrees(np.unwrap(a.eta[:, 5]) - np.unwrap(b.eta[:, 5])))) < 5.0
    quiet = (a.t >= 10.0) & (a.t < 25.0)  # unsaturated: the same thruster forces
    for name in ("thruster_port_n", "thruster_starboard_n", "thruster_vertical_n"):
        fa = np.array([s[name] for s, q in zip(a.state, quiet) if q])
        fb = np.array([s[name] for s, q in zip(b.state, quiet) if q])
        assert np.max(np.abs(fa - fb)) < 0.3, name


@pytest.mark.mission
def test_saturation_reported_once_per_episode(tmp_path):
    """Full speed with a heading reversal: surge gives way to yaw; one event per episode."""
    steps = {"depth": [(0.0, 1.0)], "speed": [(0.0, 1.0)], "heading": [(0.0, 0.0), (10.0, math.pi), (20.0, 0.0)]}
    run = simulate(tmp_path, rov(), [*PERCEPTION, autopilot(), script(steps)], 30.0, environment=SEA)
    sat = events_of(run, "allocation.saturated")
    rec = events_of(run, "allocation.recovered")
    assert len(sat) >= 1 and len(sat) - len(rec) in (0, 1)  # one event per episode, each closed but the last
    assert all(r["t"] > s["t"] for s, r in zip(sat, rec))
    for e in sat:  # yaw kept (weighted), surge given up
        demanded, achieved = e["data"]["demanded"], e["data"]["achieved"]
        assert abs(achieved[0]) <= abs(demanded[0]) + 1e-9
    psi = np.degrees(np.unwrap(run.eta[:, 5]))
    assert abs(psi[np.searchsorted(run.t, 19.5)] - 180.0) < 8.0  # turned all the way, in time (at 1 m/s)


@pytest.mark.mission
def test_stale_position_setpoints_to_safe_output(tmp_path):
    """north/east fall silent at 10 s: after the 5 s timeout the horizontal thrusters go to zero."""
    steps = {"depth": [(0.0, 1.0)], "north": [(0.0, 3.0)], "east": [(0.0, 0.0)]}
    run = simulate(tmp_path, rov(), [*PERCEPTION, autopilot(), script(steps, north=10.0, east=10.0)], 20.0,
                   environment=SEA)
    stale = events_of(run, "setpoint.stale")
    assert sorted(e["data"]["variable"] for e in stale) == ["east", "north"]
    t_stale = max(e["t"] for e in stale)
    assert t_stale == pytest.approx(15.0, abs=0.3)
    for name in ("thruster_port_n", "thruster_starboard_n"):
        assert all(c["value"] == 0.0 for c in run.commands[name] if c["t"] > t_stale and c["source"] == "autopilot")
    vertical = [c["value"] for c in run.commands["thruster_vertical_n"] if t_stale < c["t"] < 20.0]
    assert any(v != 0.0 for v in vertical)  # the depth loop still works


# -- the laws alone ------------------------------------------------------------------------------------------


def test_allocator_exact_when_unsaturated_and_bounded_when_saturated():
    alloc = WrenchAllocator(0.09, 9.0, 0.6)
    for tau in [(3.0, 2.0, 0.1), (-2.0, -4.0, -0.2), (0.0, 0.0, 0.0)]:
        a = alloc.allocate(tau)
        assert not a.saturated and a.achieved == pytest.approx(tau, abs=1e-12)
    a = alloc.allocate((18.0, 12.0, 0.5))  # beyond every limit
    assert a.saturated
    assert np.all(a.forces <= 9.0 + 1e-12) and np.all(a.forces >= -5.4 - 1e-12)
    assert a.forces[2] == pytest.approx(9.0)  # heave at its limit
    assert 0.0 < a.achieved[2] <= 0.5 and a.achieved[0] < 18.0


def test_position_law_transit_capture_weathervane_and_release():
    law = PositionLaw(1.0, 2.0, 0.4, lookahead=0.5, cross_damping=3.0, weathervane_gain=0.05, max_offset=1.0,
                      reaim_distance=1.0)
    mode, psi_d, u_d, _ = law.update(10.0, 0.0, 0.0, 0.0, math.pi / 2, 0.0, 0.0, 0.5, 0.02)
    assert mode == "transit" and psi_d == pytest.approx(0.0) and u_d == pytest.approx(0.0, abs=1e-12)  # turn first
    mode, psi_d, u_d, _ = law.update(10.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.02)
    assert u_d == pytest.approx(0.5)
    # captured facing 0.1 rad: psi_w = 0.1; the target 0.5 m ahead, 0.1 m to port of the vehicle
    mode, psi_d, u_d, along = law.update(10.0, 0.0, 9.5, 0.1, 0.1, 0.0, 0.0, 0.5, 0.02)
    assert mode == "hold" and u_d is None
    assert along == pytest.approx(0.5 * math.cos(0.1) - 0.1 * math.sin(0.1))
    e_c = -0.5 * math.sin(0.1) - 0.1 * math.cos(0.1)
    assert law.cross == pytest.approx(e_c)
    assert psi_d == pytest.approx(0.1 + math.atan(e_c / 0.5), abs=1e-3)  # nose towards the target's side
    assert law.psi_w == pytest.approx(0.1 + 0.05 * e_c * 0.02)  # the integral turns psi_w the same way
    # drifting towards the target (v_c < 0 with the target to port): the damping takes the offset back
    _, psi_damped, _, _ = law.update(10.0, 0.0, 9.5, 0.1, 0.1, 0.0, -0.1, 0.5, 0.02)
    assert psi_damped > psi_d
    # pushed 1.2 m past the target along psi_w: the current is from behind, psi_w is re-aimed at the target
    mode, psi_d, _, _ = law.update(10.0, 0.0, 11.2, 0.0, 0.1, 0.0, 0.0, 0.5, 0.02)
    assert mode == "hold" and law.reaims == 1
    assert math.cos(law.psi_w) == pytest.approx(-1.0) and math.cos(psi_d) == pytest.approx(-1.0)  # facing south
    mode, *_ = law.update(10.0, 0.0, 12.5, 0.0, 0.0, 0.0, 0.0, 0.5, 0.02)
    assert mode == "transit"
