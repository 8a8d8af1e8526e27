"""The safety envelope: graded, latched responses to operating limits, independent of the decision agent.

The envelope (``safety-envelope``, slow loop) watches a few operating limits
and publishes :class:`~eaauvs._messages.SafetyState` on ``safety/state`` at
every tick, and at once on every change. Action agents obey it
(:mod:`eaauvs._action`): at ``hold`` and ``surface`` they track its
``override`` setpoints instead of anyone else's, at ``all_stop`` they command
their safe state. It needs nothing from the decision agent, so a crashed or
confused decision agent cannot keep the vehicle from surfacing.

**Limits** (each optional; a mission's ``safety:`` section holds them):

============== ===================================================== ===================== =================
limit          measured from                                          stages (default)      response
============== ===================================================== ===================== =================
max_depth      best valid ``depth`` rep (value.depth); if none is     warn 90 %, limit,     warn, hold,
               valid, the ``navigation`` estimate (value.z)           limit + 1 m           surface
depth_estimate (with max_depth) no valid depth estimate for 3 s        lost                  surface
region         ``navigation`` x, y: a north/east box, or a circle     5 m inside, boundary, warn, hold,
                                                                      10 m outside          surface
min_altitude   best valid ``altitude`` rep                            1.5 x limit, limit    warn, surface
mission_time   the mission clock                                      90 %, limit           warn, surface
leak           ``sensor/leak`` (detected) and ``danger.leak`` events   wet                   surface
battery        ``sensor/battery`` (soc) and ``danger.low_battery``     0.3, 0.2, 0.1         warn, surface,
                                                                                            surface
adhesion       ``danger.adhesion`` events; optionally the hull         off the hull          all_stop
               ``range`` rep beyond ``max_hull_range_m``
============== ===================================================== ===================== =================

``hold`` that does not bring a limit back within ``escalate_after_s``
(max_depth and region: 30 s) becomes the limit's severe response
(``surface``). The stages and responses are parameters of each limit.

**Persistence.** A stage responds only after its condition has held
continuously for ``persist_s`` (a glitch does nothing). Conditions are
evaluated at every tick *and* in callbacks on the samples and
representations they come from, so a response comes at the sample that
completes the window, not at the next slow tick. Events from the diagnostic
agent (``danger.*``) are already debounced there and act at once.

**Hysteresis.** Once a stage is in force its condition counts as present
until the value is back inside a clear threshold (``hysteresis_*`` inside
the trigger threshold), and, for the leak, until ``clear_s`` have passed
without it: a value hovering at a threshold does not flap.

**Latching and acknowledgement.** ``warn`` is not latched: it clears by
itself with hysteresis. ``hold``, ``surface`` and ``all_stop`` are latched,
as ArduSub's failsafes and DUNE's supervisors latch: the level stays until
the condition has cleared *and* an :class:`~eaauvs._messages.Acknowledge` on
``command/ack`` names the limit (``limits: []`` names every latched limit
whose condition has cleared). ``command/ack`` is written only by the
interface agent, after it has verified the operator's signed ``operator/ack``
(:mod:`agents.interface`); ``by`` is then the authenticated signer. An acknowledgement while a condition holds is
refused with a ``safety.ack_refused`` event that says why.

**Overrides.** On entering ``hold``: ``depth`` = the current depth (never
deeper than ``max_depth.limit_m - 2 x hysteresis_m``, so that holding
clears the condition), ``heading`` = the current
heading, ``speed`` = ``hold_speed_m_s``, ``north``/``east`` = the current
position (``hold_position``). On entering ``surface``: ``depth`` = 0, the
held heading, ``speed`` = ``surface_speed_m_s``. ``all_stop`` has no
override: the action agents command their safe state.

The speeds and ``hold_position`` suit the kind of vehicle, so each vehicle
plug-in declares its own (``Vehicle.safety_defaults``); the runtime gives
them to the envelope where the mission does not. A hovering vehicle (the
OpenROV) stops and holds its station (speeds 0, ``hold_position``) and
surfaces by heave thrust on the depth setpoint. A torpedo keeps way on, with
no station: its fins steer and hold depth only through the water. The
``torpedo``'s 9 N of buoyancy (B = 308 N > W = 299 N) needs about 1 m/s to
be held down (hold and surface at 1.0 m/s); the ``remus100`` holds and
surfaces at 1.5 m/s. The parameters' own defaults (0, 0, a station) are the
hovering vehicle's.

**Events.** ``safety.<limit>`` (warning for ``warn``, critical for the others)
whenever a limit's level rises; ``safety.cleared`` (info) when a condition
clears (the level drops for ``warn``; a latched one awaits acknowledgement);
``safety.acknowledged``; ``safety.ack_refused`` (warning).

**Bad input.** Samples are validated on the bus (a malformed payload never
reaches the envelope); a representation value that is missing, not a number
or not finite is treated as no measurement.
"""


from agents.safety.envelope import SafetyEnvelope
from agents.safety.limits import Adhesion, BatteryLimits, Leak, MaxDepth, MinAltitude, MissionTime, OperatorLink, Region, SafetyParams

__all__ = ["SafetyEnvelope", "SafetyParams", "MaxDepth", "Region", "MinAltitude", "MissionTime", "Leak",
           "BatteryLimits", "Adhesion", "OperatorLink"]
