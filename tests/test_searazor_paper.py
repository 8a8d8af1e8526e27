"""Seed 000's simulation results (Figures 13-16), from recordings of the shipped Searazor missions.

Each mission runs once through the CLI (real runtime, real Zenoh on loopback), recorded; the claims
are then measured from the recording. Our sign for theta, the thruster angle and the moments is
minus the paper's (see vehicles/searazor.py): the paper's theta = -23 deg is +23 deg here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from eaauvs._plot import lag, load_signals, settling_time

pytestmark = pytest.mark.mission


THETA = 0.40143  # rad, 23 deg: the paper's -23 deg


def record(name: str, shipped_run) -> tuple[dict, object]:
    result, path = shipped_run(name)  # the run the every-mission test makes too: once per session
    assert result["status"] == "succeeded", result
    return result, load_signals(path)


@pytest.fixture(scope="module")
def attitude(shipped_run):
    return record("searazor-attitude", shipped_run)


@pytest.fixture(scope="module")
def steering(shipped_run):
    return record("searazor-steering", shipped_run)


@pytest.fixture(scope="module")
def stabilisation(shipped_run):
    return record("searazor-stabilisation", shipped_run)


def window(t: np.ndarray, v: np.ndarray, t0: float, t1: float = math.inf) -> np.ndarray:
    return v[(t >= t0) & (t <= t1)]


# -- Figure 13 ------------------------------------------------------------------------------------


def test_figure_13_settles_within_10_percent_of_the_papers_7_s(attitude):
    result, sig = attitude
    t, theta = sig.get("state.theta_surface_rad")
    settle = settling_time(t, theta, THETA, 0.02 * THETA)  # the 2 % band
    assert 6.3 <= settle <= 7.7, settle
    assert abs(theta[-1] - THETA) < 0.005
    # the controller saw it through the perception agent, not the truth
    tr, perceived = sig.get("rep.hull_attitude.theta_surface")
    assert np.abs(np.interp(t[t > 1.0], tr, perceived) - theta[t > 1.0]).max() < math.radians(1.0)


def test_figure_13_thruster_negative_in_the_ramp_then_positive_once_the_wheels_drive(attitude):
    _, sig = attitude
    t, alpha = sig.get("state.thruster_angle_rad")
    paper = -alpha  # the paper's sign
    assert window(t, paper, 0.05, 0.9).max() < 0.0  # "tilting the thruster to a negative angle in the first 0.9 s"
    assert window(t, paper, 0.05, 0.9).min() < -math.radians(20.0)  # a real tilt, not noise
    assert window(t, paper, 1.4, 2.0).max() < 0.0  # still negative while the wheels are still
    after = window(t, paper, 2.5)
    assert after.min() > 0.0 and np.mean(after) > math.radians(4.0)  # "soon switches to a positive value"
    first_positive = t[(t > 2.0) & (paper > 0.0)][0]
    assert 2.0 < first_positive < 2.5
    # the wheels did start at 2 s and climb
    tw, w = sig.get("state.wheel_left_speed_rad_s")
    assert np.abs(window(tw, w, 0.0, 1.95)).max() < 0.1 and window(tw, w, 3.0).min() > 6.0


def test_figure_13_the_servo_lags_the_controller_output(attitude):
    _, sig = attitude
    tc, cmd = sig.get("actuator.thruster_angle_rad")
    ta, alpha = sig.get("state.thruster_angle_rad")
    grid = ta[(ta >= tc[0]) & (ta <= tc[-1])]
    command = np.interp(grid, tc, cmd)
    actual = np.interp(grid, ta, alpha)
    delay = lag(grid, command, actual)
    # the servo's 0.05 s time constant, plus up to one control period of transport to the plant
    assert 0.04 <= delay <= 0.08, delay
    assert np.sqrt(np.mean((actual - command) ** 2)) > math.radians(0.5)  # visibly behind the command
    # the plant's own report: commanded and actual orientation differ by the rate-limited, lagged servo
    _, c = sig.get("state.thruster_angle_cmd_rad")
    _, lim = sig.get("state.thruster_angle_limited_rad")
    assert lag(ta, c, alpha) >= 0.035 and np.abs(np.diff(lim)).max() <= 5.0 * 0.01 + 1e-9  # 5 rad/s


# -- Figure 14 ------------------------------------------------------------------------------------


def test_figure_14_turns_0_6_rad_within_10_percent_with_the_right_wheel_slower(steering):
    _, sig = steering
    t, heading = sig.get("state.heading_surface_rad")
    assert np.abs(window(t, heading, 0.0, 1.7)).max() < 0.01  # straight until the differential motion
    turned = heading[-1]
    assert 0.54 <= turned <= 0.66, turned
    assert abs(turned - 0.6) / 0.6 < 0.05
    _, left = sig.get("state.wheel_left_speed_rad_s")
    _, right = sig.get("state.wheel_right_speed_rad_s")
    turning = (t > 2.1) & (t < 2.9)
    assert np.all(right[turning] < left[turning] - 2.5)  # the inside (right) wheel is slower
    assert abs(np.mean(right[turning]) - 3.125) < 0.1 and abs(np.mean(left[turning]) - 6.25) < 0.1
    first = t[(t > 1.0) & (left - right > 0.1)][0]
    assert 1.7 <= first <= 1.8  # the differential motion starts 1.7 s after release
    late = t > 4.0
    assert np.abs(left[late] - right[late]).max() < 0.05  # back in synchronisation
    assert np.abs(window(t, heading, 4.0) - turned).max() < 0.01  # and the heading holds


# -- Figures 15 and 16 ------------------------------------------------------------------------------


def test_figure_15_theta_stays_in_the_papers_band_from_the_moment_it_is_set(stabilisation):
    _, sig = stabilisation
    t, theta = sig.get("state.theta_surface_rad")
    paper_deg = -np.degrees(theta)
    assert paper_deg.min() >= -28.0 and paper_deg.max() <= -16.0
    assert paper_deg.max() - paper_deg.min() > 6.0  # the disturbance does move it, as in Figure 15
    tz, z = sig.get("truth.z")
    assert np.ptp(z) < 0.02  # the wheels are fixed: one degree of freedom about the axle
    _, d = sig.get("state.disturbance_moment_nm")
    assert np.abs(d).max() > 0.5


def test_figure_16_the_thruster_takes_the_fluctuation_the_wheels_far_less(stabilisation):
    _, sig = stabilisation
    t, m_thr = sig.get("state.thruster_moment_nm")
    _, m_wh = sig.get("state.wheels_moment_nm")
    _, m_dis = sig.get("state.disturbance_moment_nm")
    # the thruster follows the disturbance against it: strongly anti-correlated once low-passed
    kernel = np.ones(50) / 50  # 0.5 s moving average
    smooth = lambda x: np.convolve(x, kernel, mode="valid")  # noqa: E731
    corr = np.corrcoef(smooth(m_thr), smooth(m_dis))[0, 1]
    assert corr < -0.8, corr
    assert np.std(m_thr) > 10.0 * np.std(m_wh)  # "the contribution from the wheels shows less fluctuation"
    assert np.std(m_wh) > 0.0
