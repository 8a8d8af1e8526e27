"""Who made a residual: the isolation of the diagnostic agent's physics checks, and the set of checks of one
vehicle with its probation (see agents/diagnostic/checks/residual.py for the residuals themselves)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .checks.attitude_gyro import ImuCheck
from .checks.residual import DvlIntervalCheck, ResidualCheck
from .checks.strapdown import StrapdownCheck
from .checks.vertical import VerticalCheck
from .geometry import Vec3
from .inputs import Inputs
from .params import PhysicsParams

__all__ = ["Verdict", "isolate_vertical", "isolate_strapdown", "PhysicsChecks"]

AXES = "xyz"
EVIDENCE_S = 3.0  # s after a residual's onset before the depth is blamed: the DVL's step test needs that long
LINEAR_OVERRIDE_S = 10.0  # s a constant residual rate must hold to undo an earlier verdict of a ramp


@dataclass
class Verdict:
    """What a tripped check concludes: the sensor blamed (None: undecided), the candidates, and why."""

    blamed: str | None
    candidates: tuple[str, ...]
    why: str
    detail: dict[str, float | str | None] = field(default_factory=dict)


def _significant(rate: float, sigma: float, floor: float) -> bool:
    return abs(rate) > max(3.0 * sigma, floor)


def isolate_vertical(v: VerticalCheck, strap: StrapdownCheck | None, imu: ImuCheck | None, t: float,
                     suspect: set[str]) -> Verdict:
    """Who made the vertical residual: the pressure sensor, the DVL or the IMU (see the module docstring)."""
    p = v.p
    t0 = v.run_began() or t
    t0 = min(t0, t - 4.0)
    r = v.history.rate(t0)
    rate = r[0][0] if r is not None else 0.0
    v.rate = rate
    detail: dict[str, float | str | None] = {"residual_m_s": rate, "cusum_m": max(v.cusum.high[0], v.cusum.low[0])}
    on_probation = [s for s in v.sensors if s in suspect]
    if on_probation:
        return Verdict(None, tuple(on_probation), "an input is already suspect", detail)
    if imu is not None and (imu.stepped(t, t - t0 + 2.0) or imu.cusum.fraction() >= 0.5):
        return Verdict("imu", ("imu",), "the IMU's attitude disagrees with its gyro as the depth rate departs", detail)
    if strap is not None and strap.history.rate(t0) is not None:
        rates, sigma, _ = strap.history.rate(t0)  # type: ignore[misc]
        detail["strapdown_m_s2"] = rates[2]
        u = max(v.speed, 0.1)
        expected = u / p.noise.g * rates[0]  # the depth rate a pitch error would give with that x residual
        floor = p.strap_allowance + strap.speed * p.noise.gyro_bias_rad_s
        if _significant(rates[0], sigma, floor) and abs(rate - expected) <= p.pitch_ratio_tolerance * abs(rate):
            return Verdict("imu", ("imu",), "depth rate and the IMU-vs-DVL surge residual in the ratio u/g of a "
                           "pitch error", detail)
        heave = _significant(rates[2], sigma, floor)
        lateral = max(abs(rates[0]), abs(rates[1]))
        if strap.verdict is not None and strap.verdict.blamed is None:
            return Verdict(None, strap.verdict.candidates, "the DVL and the IMU already disagree, and the evidence "
                           "does not single one out", detail)
        stepped = strap.stepped(t, t - t0 + 2.0) and 2 in strap.step_axes and 2 in strap.steady(t)
        if stepped or (heave and abs(rates[2]) >= lateral):
            return Verdict("dvl", ("dvl",), "the DVL's heave disagrees with the IMU's acceleration as well", detail)
        if heave or strap.stepped(t, t - t0 + 2.0) or _significant(lateral, sigma, floor):
            return Verdict(None, ("dvl", "imu"), "the DVL and the IMU disagree as well, mostly across the heave: a "
                           "roll or pitch error as much as the DVL's", detail)
    shape = v.shape(t)
    if shape is None:
        return Verdict(None, ("pressure", "dvl", "imu"), "the residual's growth does not yet tell a depth drift "
                       "from a velocity drift", detail)
    kind, onset, now_rate, block = shape
    detail["onset_s"], detail["residual_m_s"] = onset, now_rate
    began = v.run_began()
    contradicted = False
    if kind == "linear":
        if v.linear_since is None:
            v.linear_since = t
    else:
        v.linear_since = None
    if kind == "quadratic" and t - onset >= 6.0 * block:
        v.quadratic_run = began
    elif began is not None and v.quadratic_run == began:
        # once a ramp, the run stays one (a ramp's start looks like a step), unless the rate has since been
        # found flat for long: a depth drift whose first seconds fell on a healthy residual's wander
        if kind == "linear" and t - v.linear_since >= max(LINEAR_OVERRIDE_S, 4.0 * block):
            v.quadratic_run = None
        else:
            contradicted = kind == "linear"
            kind = "quadratic"
    if t - onset < max(EVIDENCE_S, 4.0 * block):
        return Verdict(None, ("pressure", "dvl", "imu"), "too soon after the onset for the DVL's and IMU's own "
                       "evidence", detail)
    if kind == "quadratic":
        return Verdict(None, ("pressure", "dvl", "imu") if contradicted else ("dvl", "imu"),
                       "the unexplained depth grows quadratically, as a velocity drift (DVL or attitude) makes it, "
                       "not a depth drift", detail)
    if strap is None and imu is None:
        return Verdict(None, ("pressure", "dvl", "imu"), "no third source to tell the depth from the heave", detail)
    return Verdict("pressure", ("pressure",), "the depth rate departs from the DVL heave, which the IMU's "
                   "acceleration and attitude confirm", detail)


def isolate_strapdown(s: StrapdownCheck, v: VerticalCheck | None, imu: ImuCheck | None, t: float,
                      suspect: set[str]) -> Verdict:
    """Who made the IMU-vs-DVL residual: the DVL or the IMU."""
    p = s.p
    axes = s.cusum.over() or sorted(s.step_axes)
    t0 = min([x for x in (s.run_began(), s.step_t) if x is not None] or [t])
    t0 = min(t0, t - 2.0)
    r = s.history.rate(t0)
    detail: dict[str, float | str | None] = {"axes": "".join(AXES[i] for i in axes)}
    if r is not None:
        for i in range(3):
            detail[f"residual_{AXES[i]}_m_s2"] = r[0][i]
    on_probation = [x for x in s.sensors if x in suspect]
    if on_probation:
        return Verdict(None, tuple(on_probation), "an input is already suspect", detail)
    if imu is not None and (imu.stepped(t, t - t0 + 2.0) or imu.cusum.fraction() >= 0.5):
        return Verdict("imu", ("imu",), "the IMU's attitude disagrees with its gyro as well", detail)
    if s.noisy() and not s.cusum.over():
        detail["mean_nis"] = s.mean_nis()
        return Verdict("dvl", ("dvl",), "the DVL's velocity is noisier than its model while the IMU's attitude "
                       "and gyro agree", detail)
    steady = s.steady(t)
    if s.stepped(t, t - t0 + 2.0) and axes and all(i in steady for i in axes):
        return Verdict("dvl", ("dvl",), "the DVL's velocity stepped while the IMU's acceleration did not", detail)
    if r is None:
        return Verdict(None, ("dvl", "imu"), "too short to tell", detail)
    rates, sigma, _ = r
    if 0 in axes and v is not None:
        vr = v.history.rate(t0)
        if vr is not None:
            u = max(s.speed, 0.1)
            expected = u / p.noise.g * rates[0]
            vrate, vsigma = vr[0][0], vr[1]
            if abs(expected) > 3.0 * vsigma and abs(vrate - expected) <= p.pitch_ratio_tolerance * abs(expected):
                return Verdict("imu", ("imu",), "the depth rate confirms a pitch error of the IMU", detail)
            if abs(expected) > 3.0 * vsigma and abs(vrate) < (1.0 - p.pitch_ratio_tolerance) * abs(expected):
                return Verdict("dvl", ("dvl",), "the depth rate clears the IMU's pitch: the DVL's surge is off",
                               detail)
    if axes == [2]:
        return Verdict("dvl", ("dvl",), "the DVL's heave disagrees with the IMU's acceleration", detail)
    return Verdict(None, ("dvl", "imu"), "the DVL and the IMU disagree; the evidence does not single one out",
                   detail)


# -- the whole set -----------------------------------------------------------------------------------------

class PhysicsChecks:
    """The IMU, strapdown and vertical checks of one vehicle, their shared inputs, verdicts and probation."""

    def __init__(self, p: PhysicsParams) -> None:
        self.p = p
        self.inputs = Inputs(p.noise)
        self.inputs.imu_max_gap = p.imu_max_gap
        self.imu = ImuCheck(p)
        self.strapdown = StrapdownCheck(p, self.inputs)
        self.vertical: dict[str, VerticalCheck] = {}
        self.imu_seen = False
        self.suspended: dict[str, set[str]] = {}  # check name -> the sensors that suspend it
        self.previous_tick: float | None = None

    def feed_imu(self, t: float, att: Vec3, rate: Vec3, force: Vec3 | None) -> None:
        self.imu_seen = True
        taken = self.imu.feed(t, att, rate)  # a spike's gravity is not integrated: the last good attitude's is
        self.inputs.add_imu(t, taken, rate, force, self.imu.bias)

    def feed_dvl(self, t: float, v: Vec3 | None) -> None:
        self.inputs.add_dvl(t, v)

    def feed_depth(self, source: str, t: float, z: float) -> None:
        if source not in self.vertical:
            self.vertical[source] = VerticalCheck(self.p, self.inputs, source)
        self.inputs.add_depth(source, t, z)

    def checks(self) -> list[tuple[str, ResidualCheck]]:
        out: list[tuple[str, ResidualCheck]] = [("imu", self.imu), ("strapdown", self.strapdown)]
        out += [(f"vertical/{s}", c) for s, c in self.vertical.items()]
        return out

    def tick(self, now: float, conditions: dict[str, set[str]], suspect: dict[str, set[str]]) -> None:
        """Judge what has arrived. ``conditions``: per sensor, the detectors (by name; a check's own is its name)
        whose fault condition on it holds: a check is suspended while another detector's does, and restarts
        afresh after, its consistency counted from the previous step; ``suspect``: sensors whose alarms are
        still raised, by detector as well (a check's inconsistency is theirs: it keeps them on probation)."""
        latest = max(self.inputs.last_imu(), self.inputs.dvl_t[-1] if self.inputs.dvl_t else -math.inf)
        since = self.previous_tick
        self.previous_tick = now
        for name, check in self.checks():
            blocked = {s for s in check.sensors if conditions.get(s, set()) - {name}}
            was = self.suspended.get(name, set())
            self.suspended[name] = blocked
            if blocked or was:
                if not blocked or not was:  # suspended now, or free again: afresh either way
                    if isinstance(check, DvlIntervalCheck):
                        check.restart_at(latest, None if blocked else since)
                    else:
                        check.restart(None if blocked else since)
                if blocked:
                    continue
            if isinstance(check, DvlIntervalCheck):
                check.tick(now)
        self.imu.paused = bool(self.suspended.get("imu"))
        for name, check in self.checks():
            if self.suspended.get(name) or not check.tripped(check.last_t if check.last_t is not None else now):
                check.verdict = check.tripped_since = check.verdict_since = None
                continue
            if check.tripped_since is None:
                check.tripped_since = now
            t = check.last_t if check.last_t is not None else now
            previous = check.verdict
            if previous is not None and previous.blamed is not None and check.verdict_since is not None and \
                    now - check.verdict_since >= check.persist and check.cusum.fraction() >= 0.5:
                continue  # a culprit raised stays the culprit while its residual stays large
            others = {s for s, owners in suspect.items() if owners - {name}}
            if check is self.imu:
                verdict = Verdict("imu", ("imu",), "the attitude disagrees with the gyro", {})
                if "imu" in others:
                    verdict = Verdict(None, ("imu",), "already suspect", {})
            elif check is self.strapdown:
                vertical = next(iter(self.vertical.values()), None)
                verdict = isolate_strapdown(self.strapdown, vertical, self.imu if self.imu_seen else None, t,
                                            others)
            else:
                verdict = isolate_vertical(check, self.strapdown if self.strapdown.running(now) else None,  # type: ignore[arg-type]
                                           self.imu if self.imu_seen else None, t, others)
            if previous is None or verdict.blamed != previous.blamed:
                check.verdict_since = now
            check.verdict = verdict

    def confirmed(self, sensor: str, now: float, window: float) -> bool:
        """True unless a running check that involves ``sensor`` has not been consistent for ``window`` s."""
        for name, check in self.checks():
            if sensor not in check.sensors or self.suspended.get(name):
                continue
            if isinstance(check, DvlIntervalCheck):
                if not check.running(now):
                    continue
            elif check is self.imu and (check.last_t is None or now - check.last_t > 1.5):
                continue
            if check.consistent_since is None or check.last_t is None or \
                    check.last_t - check.consistent_since < window - 1e-9:
                return False
        return True

    def suspicion(self) -> dict[str, float]:
        """Per sensor, the largest fraction of a threshold of a check that suspects it: every candidate of a
        verdict that could not single out a culprit, the culprit of one that could (until its alarm is raised
        the sensor is only suspect), and the pressure sensor for a vertical residual on its way up."""
        out: dict[str, float] = {}
        for _, check in self.checks():
            verdict = check.verdict
            t = check.last_t if check.last_t is not None else 0.0
            if verdict is not None:
                for s in (verdict.blamed,) if verdict.blamed is not None else verdict.candidates:
                    out[s] = max(out.get(s, 0.0), check.fraction(t))
            elif isinstance(check, VerticalCheck) and check.cusum.fraction() > 0.0:
                out["pressure"] = max(out.get("pressure", 0.0), 0.5 * check.cusum.fraction())
        return out
