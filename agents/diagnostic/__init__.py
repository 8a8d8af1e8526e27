"""The diagnostic agent (``diagnostic``), one concept per module:

- ``agent.py``: the agent: its inbox, the dispatch of samples to the checks on the sensors' declarations, the
  slow step, and the verdicts it publishes (events, invalidations, restorations, trust);
- ``checks/``: the checks, one module each, behind one interface (``checks/base.py``);
- ``alarm.py``: an alarm's persistence, flap damping and probation;
- ``params.py``: the parameters, the streams' check policies, the cross checks' thresholds;
- ``sensors.py``: the sensors' declarations (what each sends, how it is checked, what it produces);
- ``inputs.py``: the noise model and the samples the physics cross checks share;
- ``own_motion.py``: the vehicle's own motion as the checks see it;
- ``isolation.py``: who made a cross check's residual, and the set of cross checks with their probation;
- ``opportunities.py``: what a behaviour can use again or newly;
- ``texts.py``: the sentences of the alarms that say more than "<subject>: <what>";
- ``geometry.py``, ``values.py``: rotations, and reading and interpolating the values checked.
"""

from .agent import ANGLE_FIELDS, Diagnostic
from .alarm import Alarm
from .checks.stream import StreamMonitor
from .params import REP_POLICIES, SENSOR_POLICIES, DiagnosticParams, PhysicsParams, StreamPolicy

__all__ = ["Diagnostic", "DiagnosticParams", "StreamPolicy", "PhysicsParams", "REP_POLICIES", "SENSOR_POLICIES",
           "ANGLE_FIELDS", "Alarm", "StreamMonitor"]
