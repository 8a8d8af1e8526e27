"""A mission's chart: what a plan view draws besides the track, known from the mission file alone.

The planned points of every behaviour of every plan task and contingency (each behaviour says which through
:meth:`eaauvs._behaviour.Behaviour.chart`), the safety envelope's region and depth limit, the sea floor's
depth, and the obstacles the mission declares. The interface agent publishes it on ``telemetry/chart``
(:class:`~eaauvs.operator_messages.PlanChart`) for operator consoles.
"""

from __future__ import annotations

from typing import Any

from ._mission import Mission
from .operator_messages import ChartObstacle, ChartRegion, ChartRoute, PlanChart
from ._registry import Registry

__all__ = ["mission_chart"]


def _routes(mission: Mission, registry: Registry) -> list[ChartRoute]:
    out: list[ChartRoute] = []
    tasks = [(t, False) for t in mission.plan.tasks] + [(c.task, True) for c in mission.plan.contingencies]
    for task, contingency in tasks:
        for b in task.behaviours:
            plug = registry.get("behaviours", b.type)
            if plug is None:
                continue
            model = plug.params_model
            params = model.model_validate(b.params) if model is not None else None
            points = plug.obj.chart(params)
            if points:
                out.append(ChartRoute(task=task.name, behaviour=b.behaviour_name, contingency=contingency,
                                      points=[(float(n), float(e)) for n, e in points]))
    return out


def _number(v: Any, key: str) -> float | None:
    """``max_depth: 30`` or ``max_depth: {limit_m: 30}``."""
    if isinstance(v, dict):
        v = v.get(key)
    return float(v) if isinstance(v, (int, float)) else None


def mission_chart(mission: Mission, registry: Registry, t: float = 0.0) -> PlanChart:
    """The chart of a validated mission (its behaviours' parameters are checked again here, as the decision
    agent does)."""
    safety = mission.safety if isinstance(mission.safety, dict) else {}
    region = None
    r = safety.get("region")
    if isinstance(r, dict):
        region = ChartRegion(**{k: r[k] for k in ("north_m", "east_m", "centre_m", "radius_m") if r.get(k) is not None})
    obstacles = []
    for o in mission.environment.obstacles:
        if o.type == "sphere":
            obstacles.append(ChartObstacle(type="sphere", centre=(o.center[0], o.center[1]), radius=o.radius))
        elif o.type == "cylinder":
            obstacles.append(ChartObstacle(type="cylinder", centre=o.center, radius=o.radius))
        else:
            obstacles.append(ChartObstacle(type="wall", start=o.start, end=o.end))
    return PlanChart(t=t, routes=_routes(mission, registry), region=region,
                     max_depth_m=_number(safety.get("max_depth"), "limit_m"),
                     bottom_depth_m=mission.environment.bottom_depth, obstacles=obstacles)
