"""Force contributors: each a pure ``force(state, inputs, env) -> tau`` in the body frame."""

from .damping import Damping
from .disturbance import Disturbance
from .restoring import Restoring

__all__ = ["Damping", "Disturbance", "Restoring"]
