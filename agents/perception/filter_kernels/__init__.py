"""The arithmetic of the two estimation filters as numba kernels: the AHRS's MEKF and the navigation EKF.

The equations are those of the agents' module docs (:mod:`agents.perception.ahrs`,
:mod:`agents.perception.navigation`), written out in float64 scalars and small
fixed-size loops on preallocated arrays, so that one IMU sample
(:func:`ahrs_sample`) or one navigation tick (:func:`nav_tick`) is one compiled
call taking plain floats and returning a tuple of floats. One module per kind
of kernel:

- :mod:`.layout`: :class:`~.layout.Layout`, the flat vectors' fields declared
  once, in order, their offsets computed; and the scratch vector both filters
  share (``WORK``, the ``W_*`` offsets);
- :mod:`.update`: the gated Joseph-form update both filters correct with;
- :mod:`.ahrs`: the AHRS (``AHRS_STATE``, ``AHRS_CONFIG``: the ``A_*`` and
  ``AC_*`` offsets; :func:`ahrs_config` fills its parameters);
- :mod:`.navigation`: the navigation filter (``NAV_STATE``, ``NAV_CONFIG``:
  the ``N_*`` and ``NC_*`` offsets; :func:`nav_config`).

Each filter keeps its state in one float64 vector (the 6x6 covariance is
stored row by row), its constant parameters in a second and its scratch space
in a third. Nothing is allocated per call.

Every correction is the Joseph-form update of :func:`.update._joseph`: S = H P H^T + R,
NIS = y^T S^-1 y, rejected when NIS > gate. S (1x1 or 3x3 here) is inverted
explicitly by its adjugate. S is positive definite whenever P is positive
semi-definite and R positive definite; an S that is not (Sylvester's criterion
fails, or an entry is not finite: a covariance gone wrong) rejects the
measurement with NIS = inf, as a measurement beyond the gate. The numpy
filters before these raised np.linalg's LinAlgError on a singular S and let a
NaN through.

The kernels of :mod:`.ahrs` and :mod:`.navigation` compile in the laws of
:mod:`.update` and the offsets of :mod:`.layout`; their numba cache is stamped
with those files too (``eaauvs.kinematics.njit``), so an edit of either
compiles them again, once.
"""

from __future__ import annotations

from .ahrs import (A_B, A_GYRO, A_NIS, A_P, A_Q, AC_ACCEL_GATE, AC_ACCEL_SIGMA, AC_BIAS_SIGMA, AC_BIAS_WALK,
                   AC_EULER_SIGMA2, AC_FLOOR2, AC_G, AC_GATE, AC_GYRO_NOISE, AC_MAX_PITCH_DEG, AC_MAX_REJECTIONS,
                   AC_NIS_CLIP, AC_NIS_SOFTNESS, AC_NIS_WINDOW, AC_SIGMA_SCALE_DEG, AHRS_CONFIG,
                   AHRS_CONFIG_LAYOUT, AHRS_DOF, AHRS_STATE, AHRS_STATE_LAYOUT, RAD_TO_DEG, ahrs_config,
                   ahrs_gravity, ahrs_propagate, ahrs_reference, ahrs_sample, ahrs_start, reference_noise)
from .layout import (W_A, W_DX, W_H, W_K, W_KR, W_M, W_PHT, W_R, W_ROT, W_S, W_SINV, W_TOP, W_Y, W_Z, WORK,
                     WORK_LAYOUT, Field, Layout)
from .navigation import (N_P, N_X, NAV_CONFIG, NAV_CONFIG_LAYOUT, NAV_STATE, NAV_STATE_LAYOUT, NC_ACCEL_VAR,
                         NC_CONSTRAINT_VAR, NC_DEPTH_VAR, NC_DVL_VAR, NC_GATE_1, NC_GATE_3, NC_HAS_HULL,
                         NC_HEADING_SIGMA, NC_HULL, NC_ODOMETRY_VAR, NC_SIGMA_SCALE, POSITION_NORM_MIN, nav_config,
                         nav_predict, nav_tick, nav_update)

__all__ = [
    # the layouts
    "Field", "Layout", "AHRS_STATE_LAYOUT", "AHRS_CONFIG_LAYOUT", "NAV_STATE_LAYOUT", "NAV_CONFIG_LAYOUT",
    "WORK_LAYOUT",
    # the vectors' sizes and the offsets in them
    "AHRS_STATE", "AHRS_CONFIG", "NAV_STATE", "NAV_CONFIG", "WORK",
    "A_Q", "A_B", "A_GYRO", "A_P", "A_NIS",
    "AC_EULER_SIGMA2", "AC_FLOOR2", "AC_GATE", "AC_GYRO_NOISE", "AC_BIAS_WALK", "AC_BIAS_SIGMA", "AC_ACCEL_SIGMA",
    "AC_ACCEL_GATE", "AC_G", "AC_NIS_WINDOW", "AC_NIS_SOFTNESS", "AC_SIGMA_SCALE_DEG", "AC_MAX_PITCH_DEG",
    "AC_MAX_REJECTIONS", "AC_NIS_CLIP",
    "N_X", "N_P",
    "NC_ACCEL_VAR", "NC_HEADING_SIGMA", "NC_GATE_1", "NC_GATE_3", "NC_DVL_VAR", "NC_ODOMETRY_VAR",
    "NC_CONSTRAINT_VAR", "NC_DEPTH_VAR", "NC_SIGMA_SCALE", "NC_HAS_HULL", "NC_HULL",
    "W_H", "W_R", "W_Y", "W_Z", "W_PHT", "W_S", "W_SINV", "W_K", "W_DX", "W_A", "W_M", "W_KR", "W_ROT", "W_TOP",
    # constants of the kernels
    "AHRS_DOF", "RAD_TO_DEG", "POSITION_NORM_MIN",
    # the kernels
    "ahrs_config", "ahrs_gravity", "ahrs_propagate", "ahrs_reference", "ahrs_sample", "ahrs_start",
    "reference_noise", "nav_config", "nav_predict", "nav_tick", "nav_update",
]
