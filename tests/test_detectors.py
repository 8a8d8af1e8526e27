"""Detectors on synthetic streams with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from eaauvs._detectors import Cusum, Persistence, SpikeGate, StuckDetector, TimeoutDetector


def test_stuck_needs_both_samples_and_duration_and_noise_never_trips_it():
    rng = np.random.default_rng(1)
    d = StuckDetector(epsilon=1e-6, samples=20, duration=1.0)
    assert not any(d.sample(k * 0.1, 5.0 + rng.normal(0, 0.005)) for k in range(10_000))
    d = StuckDetector(epsilon=1e-6, samples=20, duration=1.0)
    flags = [d.sample(k * 0.1, 5.0) for k in range(40)]
    assert flags.index(True) == 19  # 20 samples, 1.9 s >= 1.0 s


def test_timeout():
    d = TimeoutDetector(timeout=0.5)
    assert d.timed_out(0.0)
    d.sample(1.0)
    assert not d.timed_out(1.5) and d.timed_out(1.51)


def test_spike_gate_passes_noise_and_rejects_a_spike():
    rng = np.random.default_rng(2)
    gate = SpikeGate(gate=5.0, sigma_floor=0.001)
    passed = [gate.test(rng.normal(0, 0.05)) for _ in range(5000)]
    assert np.mean(passed[200:]) > 0.999  # after learning the noise from a floor 50 times too small
    assert not gate.test(20.0) and gate.ratio > 50
    assert gate.test(rng.normal(0, 0.05))  # and it recovers at once


def test_cusum_catches_a_drift_a_single_step_gate_passes():
    rng = np.random.default_rng(3)
    sigma, dt, drift = 0.05, 0.1, 0.02  # 0.02 m/s drift, 10 Hz samples
    gate = SpikeGate(gate=5.0, sigma_floor=sigma)
    c = Cusum(k=0.5 * sigma, h=8 * sigma)
    alarm = None
    for i in range(2000):
        t = i * dt
        r = rng.normal(0, sigma) + (drift * (t - 20.0) if t > 20.0 else 0.0)
        assert t > 20.0 or not c.sample(r) or pytest.fail(f"false alarm at {t}")
        if t > 20.0 and alarm is None:
            gate.test(r - (drift * (t - 20.0 - dt) if t > 20.0 + dt else 0.0))
            if c.sample(r):
                alarm = t
    assert alarm is not None and alarm - 20.0 < 10.0


def test_persistence_debounces_and_has_hysteresis():
    p = Persistence(on=1.0, off=2.0)
    assert not p.update(0.0, True) and not p.update(0.5, False)  # a 0.5 s glitch: nothing
    for k in range(11):
        state = p.update(1.0 + 0.1 * k, True)
    assert state and p.transitions == [pytest.approx(2.0)]
    assert p.update(2.5, False) and p.update(4.0, False) and not p.update(4.5, False)
    for k in range(20):  # flapping faster than the windows: the state stays put
        p.update(5.0 + 0.2 * k, k % 2 == 0)
    assert not p.active and not p.flapping(9.0)
