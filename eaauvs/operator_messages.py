"""What an operator console and a vehicle's interface agent say to each other.

From the vehicle (written by its interface agent only; remote participants cannot write these keys):

- ``eaauvs/<vehicle>/telemetry``: :class:`Telemetry`, 5 Hz by default, one summary a console can draw;
- ``eaauvs/<vehicle>/telemetry/camera``: :class:`CameraImage`, a JPEG with the detected hull edges drawn,
  2 Hz and 320 px wide by default;
- ``eaauvs/<vehicle>/telemetry/authority``: :class:`AuthorityState`, on every change and once a second;
- ``eaauvs/<vehicle>/telemetry/decision``: the decision agent's latest
  :class:`~eaauvs._messages.Decision` again, once a second (it publishes ``behaviour/decision`` on change
  only), so that a console that joins late shows the choice;
- ``eaauvs/<vehicle>/telemetry/chart``: :class:`PlanChart`, what the plan view draws besides the track: the
  plan's waypoints per task, the safety envelope's region and depth limit, the obstacles the mission
  declares; once at the start and every few seconds (for consoles that join late);
- ``eaauvs/<vehicle>/operator/reply``: :class:`~eaauvs._messages.OperatorReply`, one per command.

To the vehicle: ``eaauvs/<vehicle>/operator/<command>``, each a :class:`~eaauvs._messages.SignedCommand`
whose ``body`` is the command's model below (:data:`eaauvs.commands.COMMAND_MODELS` maps the names).
Everything else a console shows comes from keys that exist already (``rep/**``, ``event/**``,
``health/**``, ``behaviour/decision``, ``safety/state``, ``truth`` in simulation).

Teleoperation axes are in [-1, 1] and mean, per vehicle:

========== ============================ ================================ ============================
vehicle    ``surge``                    ``heave``                        ``yaw``
========== ============================ ================================ ============================
openrov    surge thrust                 heave thrust (+ down)            yaw moment (+ starboard)
torpedo    speed (0 to its max)         depth rate (+ down)              heading rate (+ starboard)
remus100   speed (0 to its max)         depth rate (+ down)              heading rate (+ starboard)
searazor   wheel speed along the hull   attitude target (thruster angle) differential wheel speed
========== ============================ ================================ ============================

No axes for ``deadman_s`` (0.5 s) means all axes zero.
"""

from __future__ import annotations

from typing import ClassVar, Literal

from pydantic import Field

from ._messages import Message, SafetyLevel

__all__ = [
    "Authority", "Telemetry", "CameraImage", "AuthorityState", "PlanChart", "ChartRoute", "ChartRegion",
    "ChartObstacle",
    "MissionCommand", "SkipTask", "BehaviourCommand", "ParamChange", "ControlRequest", "Heartbeat", "Axes",
]

Authority = Literal["autonomy", "operator", "failsafe"]
Vec3 = tuple[float, float, float]
Axis = float


class Telemetry(Message):
    """One vehicle's summary (``telemetry``). Estimates come from the best valid representations (``None``
    when there is none); ``truth_*`` only in simulation. NED position (m), ZYX Euler angles (rad), body
    velocities (m/s, rad/s)."""

    t: float
    vehicle: str
    vehicle_type: str
    position: Vec3 | None = None
    attitude: Vec3 | None = None
    velocity: Vec3 | None = None
    angular_rate: Vec3 | None = None
    depth: float | None = None
    altitude: float | None = None
    speed: float | None = Field(None, description="m/s over ground (or through the water), from navigation")
    task: str = ""
    task_index: int = -1
    plan_state: Literal["idle", "running", "paused", "completed", "failed", "aborted"] = "idle"
    active: list[str] = Field(default_factory=list, description="the active behaviours")
    authority: Authority = "autonomy"
    operator: str = Field("", description="who holds the operator's authority")
    safety_level: SafetyLevel = "nominal"
    battery_soc: float | None = Field(None, ge=0.0, le=1.0)


class CameraImage(Message):
    """A reduced camera frame for consoles (``telemetry/camera``): JPEG, base64, edges drawn."""

    t: float
    width: int = Field(gt=0)
    height: int = Field(gt=0)
    jpeg: str = Field(description="base64 JPEG")
    edges: int = Field(0, ge=0, description="how many detected edges are drawn")

    wire_size: ClassVar[str] = "camera"  # remote images are bounded by network.limits.camera_bytes


class AuthorityState(Message):
    """Who controls the vehicle (``telemetry/authority``), and why it last changed."""

    t: float
    authority: Authority
    operator: str = ""
    since: float = Field(description="s, mission time of the last change")
    reason: str = ""
    lease_s: float = Field(description="s without a heartbeat before the failsafe takes over")


class ChartRoute(Message):
    """The points one behaviour of a plan task will go to, [north, east] m, in order."""

    task: str
    behaviour: str
    points: list[tuple[float, float]]
    contingency: bool = Field(False, description="a contingency's task, run only on its events")


class ChartRegion(Message):
    """The safety envelope's operating region: a box (``north_m``, ``east_m``: (min, max) m, either may be
    unbounded) or a circle (``centre_m`` [north, east], ``radius_m``)."""

    north_m: tuple[float, float] | None = None
    east_m: tuple[float, float] | None = None
    centre_m: tuple[float, float] | None = None
    radius_m: float | None = Field(None, gt=0.0)


class ChartObstacle(Message):
    """An obstacle the mission declares, seen from above: a circle (a sphere's or a vertical cylinder's
    ``centre`` [north, east] m and ``radius`` m) or a wall's segment (``start``, ``end``)."""

    type: Literal["sphere", "cylinder", "wall"]
    centre: tuple[float, float] | None = None
    radius: float | None = Field(None, gt=0.0)
    start: tuple[float, float] | None = None
    end: tuple[float, float] | None = None


class PlanChart(Message):
    """What the plan view draws besides the track (``telemetry/chart``); NED, m."""

    t: float
    routes: list[ChartRoute] = Field(default_factory=list)
    region: ChartRegion | None = None
    max_depth_m: float | None = None
    bottom_depth_m: float | None = None
    obstacles: list[ChartObstacle] = Field(default_factory=list)


class MissionCommand(Message):
    """``operator/mission``: start, pause (hold position or depth, as the vehicle can), resume or abort."""

    t: float
    action: Literal["start", "pause", "resume", "abort"]
    reason: str = ""
    by: str = Field("", description="the authenticated signer: set by the interface agent, whatever the sender says")


class SkipTask(Message):
    """``operator/skip``: end the current task and go on with the named plan task."""

    t: float
    task: str = Field(min_length=1)
    by: str = Field("", description="the authenticated signer: set by the interface agent, whatever the sender says")


class BehaviourCommand(Message):
    """``operator/behaviour``: force a behaviour of the current task active (``select``) or off
    (``inhibit``), or give it back to the decision agent's scores (``release``)."""

    t: float
    behaviour: str = Field(min_length=1)
    action: Literal["select", "inhibit", "release"]
    by: str = Field("", description="the authenticated signer: set by the interface agent, whatever the sender says")


class ParamChange(Message):
    """``operator/param``: set a parameter an agent declares tunable at run time, within its bounds."""

    t: float
    agent: str = Field(min_length=1)
    name: str = Field(min_length=1)
    value: float | int | bool | str
    by: str = Field("", description="the authenticated signer: set by the interface agent, whatever the sender says")


class ControlRequest(Message):
    """``operator/control``: ask for the operator's authority, or hand it back to autonomy."""

    t: float
    action: Literal["request", "release"]
    reason: str = ""
    by: str = Field("", description="the authenticated signer: set by the interface agent, whatever the sender says")


class Heartbeat(Message):
    """``operator/heartbeat``: keeps the operator's lease alive (a console sends 5 a second)."""

    t: float


class Axes(Message):
    """``operator/axes``: teleoperation, each axis in [-1, 1] (see the table above)."""

    t: float
    surge: Axis = Field(0.0, ge=-1.0, le=1.0)
    heave: Axis = Field(0.0, ge=-1.0, le=1.0)
    yaw: Axis = Field(0.0, ge=-1.0, le=1.0)
