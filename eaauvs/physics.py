"""Physical constants and relations that plug-ins share: gravity, sea water's density, the ZYX rotation.

Sea-water density is the UNESCO 1983 international equation of state (EOS-80; Fofonoff and Millard,
UNESCO Technical Papers in Marine Science 44), with the secant bulk modulus for pressure. Temperatures are
IPTS-68 degC, salinity in PSU, pressure in bar (gauge, sea surface = 0). The simulator's water and the
perception agents that invert hydrostatics use the same function, so a depth from pressure is exact in
simulation up to the sensor's own errors.

Euler angles are ZYX (roll phi, pitch theta, yaw psi, rad); :func:`rotation_zyx` takes body vectors
(x forward, y starboard, z down) to NED.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

__all__ = ["G", "P_ATM_PA", "PA_PER_BAR", "seawater_density", "rotation_zyx"]

G = 9.81  # m/s^2
P_ATM_PA = 101_325.0  # Pa, the standard atmosphere at the sea surface
PA_PER_BAR = 1e5


def seawater_density(salinity_psu: float, temperature_c: float, pressure_bar: float = 0.0) -> float:
    """EOS-80 density (kg/m^3). Check values: (35, 25, 0) -> 1023.343; (35, 25, 1000) -> 1062.538."""
    rho0, k0, a, b = _eos80(salinity_psu, temperature_c)
    p = pressure_bar
    if p == 0.0:
        return rho0
    k = k0 + a * p + b * p * p
    return rho0 / (1.0 - p / k)


@lru_cache(maxsize=64)
def _eos80(s: float, t: float) -> tuple[float, float, float, float]:
    """EOS-80's (rho0, K0, A, B) at salinity s (PSU) and temperature t (deg C): rho = rho0 / (1 - p / K(p)),
    K(p) = K0 + A p + B p^2, p in bar. Computed once per water (a sensor evaluates rho at every sample)."""
    rho_w = (999.842594 + 6.793952e-2 * t - 9.095290e-3 * t**2 + 1.001685e-4 * t**3
             - 1.120083e-6 * t**4 + 6.536332e-9 * t**5)
    rho0 = (rho_w + s * (0.824493 - 4.0899e-3 * t + 7.6438e-5 * t**2 - 8.2467e-7 * t**3 + 5.3875e-9 * t**4)
            + s**1.5 * (-5.72466e-3 + 1.0227e-4 * t - 1.6546e-6 * t**2) + 4.8314e-4 * s**2)
    k_w = 19652.21 + 148.4206 * t - 2.327105 * t**2 + 1.360477e-2 * t**3 - 5.155288e-5 * t**4
    k0 = (k_w + s * (54.6746 - 0.603459 * t + 1.09987e-2 * t**2 - 6.1670e-5 * t**3)
          + s**1.5 * (7.944e-2 + 1.6483e-2 * t - 5.3009e-4 * t**2))
    a = (3.239908 + 1.43713e-3 * t + 1.16092e-4 * t**2 - 5.77905e-7 * t**3
         + s * (2.2838e-3 - 1.0981e-5 * t - 1.6078e-6 * t**2) + 1.91075e-4 * s**1.5)
    b = (8.50935e-5 - 6.12293e-6 * t + 5.2787e-8 * t**2
         + s * (-9.9348e-7 + 2.0816e-8 * t + 9.1697e-10 * t**2))
    return rho0, k0, a, b


def rotation_zyx(phi: float, theta: float, psi: float) -> np.ndarray:
    """R_zyx, body to NED (Fossen 2021, Section 2.2.1)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array((
        (cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st),
        (sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf),
        (-st, ct * sf, ct * cf),
    ))
