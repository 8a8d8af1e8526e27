"""Force contributors: each a pure ``force(state, inputs, env) -> tau`` in the body frame."""

from .damping import Damping
from .disturbance import Disturbance
from .fins import Fin
from .propeller import Propeller
from .restoring import Restoring
from .vectored_thruster import VectoredThruster
from .wheels import MagneticWheel, WheelPair

__all__ = ["Damping", "Disturbance", "Fin", "MagneticWheel", "Propeller", "Restoring", "VectoredThruster", "WheelPair"]
