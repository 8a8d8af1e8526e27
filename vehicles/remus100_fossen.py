"""Comparing the REMUS 100 (:mod:`vehicles.remus100`) with Fossen's PythonVehicleSimulator.

Fossen's model has no free surface: compare with ``Remus100Params(free_surface=False)``, or start both
deeper than the hull's radius (see :mod:`vehicles.remus100`).

:func:`simulate` runs fixed commands from rest, with no agent, runtime or bus::

    import math
    from vehicles.remus100 import Remus100Params
    from vehicles.remus100_fossen import simulate
    tr = simulate({"n_rpm": 1525, "rudder_rad": math.radians(10)}, 200.0, dt=0.02,
                  integrator="semi_implicit_euler", current_speed=0.5,
                  current_direction_rad=math.radians(170),
                  params=Remus100Params(free_surface=False))
    tr.t, tr.eta, tr.nu, tr.actuators   # rows at t = k dt

On Fossen's side run his ``remus100`` with the control law replaced by the
constant ``u_control = [delta_r, delta_s, n]``, ``V_c = 0.5``, ``beta_c = 170``
(deg in his constructor) and ``sampleTime = 0.02``; his ``simData[:, 0:6]``
is ``tr.eta`` (psi unwrapped here, as his), ``simData[:, 6:12]`` is
``tr.nu`` and his last three columns (``u_actual``) are ``tr.actuators``.
Both use rho = 1026 (:func:`vehicles.remus100.fossen_environment`; a mission's environment
uses its EOS-80 density instead). ``semi_implicit_euler`` is his step
(nu and the lags forward, then the pose with the new nu) except that the
attitude is a quaternion here and Euler angles there, an O(dt) difference
(3.6e-4 m after 200 s of a 10 deg turn in a current; the bound
``SEMI_IMPLICIT_VS_FOSSEN_M`` is tested). ``rk4`` at dt = 0.02 s is within
1e-7 m of the continuous-time solution after 200 s, so against his output it
measures his integrator's error (0.05 to 0.2 m after 200 s in the tests' cases).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Mapping

import numpy as np

from eaauvs import STATE_SIZE
from eaauvs.kinematics import quat_to_euler

from .forces.remus_actuators import saturate
from .remus100 import Remus100Params, build_remus100, fossen_environment

__all__ = ["Trajectory", "simulate", "SEMI_IMPLICIT_VS_FOSSEN_M"]

# A bound on the position difference between our semi_implicit_euler and Fossen's step (Euler-angle attitude),
# 1525 rpm, rudder 10 deg, current 0.5 m/s, 200 s at dt = 0.02 s from rest: 3.6e-4 m measured (tests/test_remus100.py).
SEMI_IMPLICIT_VS_FOSSEN_M = 1e-3


@dataclass(frozen=True)
class Trajectory:
    """Samples at t = k dt: ``eta`` = x y z (NED, m), phi theta psi (ZYX, rad, psi unwrapped); ``nu`` body."""

    t: np.ndarray  # (N,)
    eta: np.ndarray  # (N, 6)
    nu: np.ndarray  # (N, 6)
    actuators: np.ndarray  # (N, 3): the lag states rudder_rad, stern_plane_rad, n_rpm (saturated)
    x: np.ndarray  # (N, 16): the plant states


def simulate(commands: Mapping[str, float], duration_s: float, dt: float = 0.02, *,
             integrator: Literal["rk4", "semi_implicit_euler"] = "rk4", params: Remus100Params | None = None,
             current_speed: float = 0.0, current_direction_rad: float = 0.0, initial: np.ndarray | None = None,
             every: int = 1) -> Trajectory:
    """Fixed ``commands`` (rudder_rad, stern_plane_rad, n_rpm; absent = 0) from rest, ``duration_s`` at ``dt``.

    A pure function: it builds its own body, contributors and environment
    (:func:`fossen_environment`), clips the commands to the actuator limits as
    the plant does, and records every ``every``-th step (the first and the
    last always; psi is unwrapped between records, so keep them closer than
    pi of yaw). ``initial`` is a 16-state to start from instead of rest.
    """
    p = params or Remus100Params()
    env = fossen_environment(current_speed, current_direction_rad, p.rho_kg_m3)
    body, contributors = build_remus100(p, env)
    unknown = sorted(set(commands) - set(body.lag_names))
    if unknown:
        raise ValueError(f"unknown REMUS 100 command(s) {unknown}; the inputs are {list(body.lag_names)}")
    if integrator not in ("rk4", "semi_implicit_euler"):
        raise ValueError(f"integrator must be 'rk4' or 'semi_implicit_euler', not {integrator!r}")
    if not dt > 0.0 or every < 1:
        raise ValueError("dt must be > 0 and every >= 1")
    inputs = {name: min(lim, max(-lim, float(commands.get(name, 0.0))))
              for name, lim in zip(body.lag_names, body.lag_limits)}
    x = body.initial_state() if initial is None else np.array(initial, dtype=float)
    if x.shape != (body.size,):
        raise ValueError(f"initial must have {body.size} values, not {x.shape}")
    step = body.rk4 if integrator == "rk4" else body.semi_implicit_euler
    n = int(round(duration_s / dt))
    keep = list(range(0, n + 1, every))
    if keep[-1] != n:
        keep.append(n)
    out = np.empty((len(keep), body.size))
    internal: dict[str, float] = {}
    j = 0
    for i in range(n + 1):
        if i == keep[j]:
            out[j] = x
            j += 1
        if i < n:
            x = step(i * dt, x, dt, inputs, env, contributors, internal)
    t = np.array(keep, dtype=float) * dt
    eta = np.empty((len(keep), 6))
    eta[:, 0:3] = out[:, 0:3]
    eta[:, 3:6] = [quat_to_euler(row[3:7]) for row in out]
    eta[:, 5] = np.unwrap(eta[:, 5])
    acts = np.array([saturate(row[STATE_SIZE:], body.lag_limits) for row in out])
    return Trajectory(t, eta, out[:, 7:13].copy(), acts, out)
