"""Pressure, DVL and IMU against each other, knowing their physics: the residuals of ``attitude_gyro.py``,
``strapdown.py`` and ``vertical.py``, their blame (``agents/diagnostic/isolation.py``) and their probation.

Each verdict that singles out a sensor, held for the check's persistence, drives that check's alarm on the
sensor (``sensor.inconsistent``, ``sensor.drift`` for a depth); a verdict that cannot tell lowers every
candidate's trust instead. A sensor's own detectors (timeout, stuck, ...) suspend the checks that involve it;
an alarm on the pressure sensor, the DVL or the IMU clears only once every cross check that involves the
sensor has run consistently for the restoration window (its ``hold``). A sample one check finds out of line
(a DVL velocity against the IMU's acceleration, an attitude against its gyro) is an info ``sensor.spike``.
"""

from __future__ import annotations

from typing import Any, Callable

from eaauvs import Representation

from ..alarm import Alarm, Target
from ..isolation import PhysicsChecks, Verdict
from ..texts import explain_cross
from ..values import extract, field_value
from .base import Check, Evidence, Findings, Note

__all__ = ["CrossCheck"]

SUSPICION_TRUST = 0.6  # trust lost at a suspicion of 1 (a residual at its threshold)


class CrossCheck(Check):
    kinds = frozenset({"velocity", "depth"})
    roles = frozenset({"imu", "dvl"})

    def __init__(self, physics: PhysicsChecks, make_alarm: Callable[..., Alarm],
                 targets: Callable[[str], Callable[[], tuple[Target, ...]]], alarms: list[Alarm],
                 rep_fresh: Callable[[str, float], bool]) -> None:
        self.physics = physics
        self.make_alarm = make_alarm
        self.targets = targets
        self.alarms = alarms  # every alarm of the agent: whose conditions suspend a check, whose probation ends
        self.rep_fresh = rep_fresh
        self.cross: dict[tuple[str, str], Alarm] = {}  # (check, sensor blamed) -> its alarm
        self._alarm("imu", "imu", "sensor.inconsistent", "sensor imu (attitude vs gyro)")
        self._alarm("strapdown", "dvl", "sensor.inconsistent", "sensor dvl (velocity vs IMU acceleration)")
        self._alarm("strapdown", "imu", "sensor.inconsistent", "sensor imu (acceleration and attitude vs DVL)")

    def _alarm(self, check: str, sensor: str, event: str, subject: str,
               targets: Callable[[], tuple[Target, ...]] | None = None) -> Alarm:
        alarm = self.make_alarm(event, subject, 0.0, 5.0, targets=targets or self.targets(sensor),
                                explain=explain_cross, sensor=sensor, owner=check)  # persistence: raisable()
        self.cross[(check, sensor)] = alarm
        return alarm

    def on_rep(self, t: float, arrival: float, rep: Representation) -> Findings:
        value = rep.value
        if rep.kind == "velocity":
            u, v, w = (extract(value, k) for k in "uvw")
            if rep.valid and u is not None and v is not None and w is not None:
                self.physics.feed_dvl(t, (u, v, w))
            elif not rep.valid:
                self.physics.feed_dvl(t, None)
        else:
            z = field_value(value, "depth")
            if rep.valid and z is not None:
                self.physics.feed_depth(rep.source, t, z)
        return ()

    def on_sample(self, role: str, name: str, arrival: float, sample: Any) -> Findings:
        if role == "imu":
            self.physics.feed_imu(sample.t, sample.attitude, sample.angular_rate, sample.specific_force)
        elif not self.rep_fresh("velocity", arrival):
            self.physics.feed_dvl(sample.t, sample.velocity if sample.bottom_lock else None)
        return ()

    def tick(self, now: float) -> Findings:
        physics = self.physics
        conditions: dict[str, set[str]] = {}
        suspect: dict[str, set[str]] = {}
        for alarm in self.alarms:
            if alarm.sensor is None:
                continue
            if alarm.condition and alarm.owner in ("", "imu"):  # a sensor's own detectors suspend the checks;
                conditions.setdefault(alarm.sensor, set()).add(alarm.owner)  # a cross check's opinion does not
            if alarm.active:
                suspect.setdefault(alarm.sensor, set()).add(alarm.owner)
        for source in physics.vertical:
            if (f"vertical/{source}", "pressure") not in self.cross:
                ident = ("depth", source)
                self._alarm(f"vertical/{source}", "pressure", "sensor.drift", f"depth/{source} vs DVL heave",
                            targets=lambda ident=ident: (ident,))
                self._alarm(f"vertical/{source}", "dvl", "sensor.inconsistent", f"sensor dvl (heave vs depth/{source})")
                self._alarm(f"vertical/{source}", "imu", "sensor.inconsistent",
                            f"sensor imu (pitch vs depth/{source} and DVL heave)")
        physics.tick(now, conditions, suspect)
        spike, physics.strapdown.spike = physics.strapdown.spike, None
        if spike is not None:
            t, axis, size = spike
            yield Note("sensor.spike", f"sensor dvl: a velocity sample at t={t:.2f} s off by {size:+.2f} m/s on body "
                       f"{'xyz'[axis]} against the IMU's acceleration; rejected",
                       {"stream": "sensor dvl", "sample_t": t, "offset_m_s": size, "rejected": True}, per="sensor dvl")
        spike, physics.imu.spike = physics.imu.spike, None
        if spike is not None:
            t, axis, size = spike
            yield Note("sensor.spike", f"sensor imu: an attitude sample at t={t:.2f} s turned {size:+.3f} rad about "
                       f"body {'xyz'[axis]} more than its gyro; rejected",
                       {"stream": "sensor imu", "sample_t": t, "offset_rad": size, "rejected": True}, per="sensor imu")
        checks = dict(physics.checks())
        for (name, sensor), alarm in self.cross.items():
            check = checks.get(name)
            verdict: Verdict | None = check.verdict if check is not None else None
            blamed = verdict is not None and verdict.blamed == sensor and \
                check.raisable(now)  # type: ignore[union-attr]
            detail = {"why": verdict.why, **verdict.detail} if blamed else None  # type: ignore[union-attr]
            yield Evidence(alarm, now, blamed, detail)
        for alarm in self.alarms:  # probation may end at this step's verdicts, not the next step's
            if alarm.active and not alarm.condition and alarm.hold is not None:
                yield Evidence(alarm, now, False)

    def trust(self, kind: str, source: str, sensor: str | None) -> float:
        suspicion = self.physics.suspicion()
        return 1.0 - SUSPICION_TRUST * suspicion[sensor] if sensor in suspicion else 1.0
