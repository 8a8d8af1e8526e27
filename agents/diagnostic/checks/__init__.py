"""The checks of the diagnostic agent, one module each.

Per stream, composed by :class:`~.stream.StreamMonitor` (``stream.py``): ``timeout.py``, ``latency.py``,
``stuck.py``, ``spike.py``. Across streams, each a :class:`~.base.Check` (``base.py``: what it observes, the
evidence it returns) that the agent dispatches to and ticks: ``cross.py`` (pressure, DVL and IMU against each
other: ``attitude_gyro.py``, ``strapdown.py``, ``vertical.py``, sharing ``residual.py``), ``yaw_rate.py``,
``lighting.py``, ``camera_motion.py``, ``coupling.py``, ``resources.py``, ``bottom_lock.py``, ``obstacle.py``,
``leak.py``, ``adhesion.py``, ``battery.py``.
"""

from .base import Check, Evidence, Finding, Findings, Note

__all__ = ["Check", "Evidence", "Note", "Finding", "Findings"]
