"""``eaauvs console``: a web operator console for running vehicles, and for recordings.

One more participant on the Zenoh network (a client, like ``eaauvs ack``): it serves a page on
127.0.0.1 that watches one or more vehicles (telemetry, plots, the plan view, the camera, the
representations, events, health, the decision agent's scores, authority and safety), and sends the
operator's commands signed with the operator's key. ``--replay FILE.mcap`` serves the same page from a
recording, with play, pause, speed and a time slider.
"""

from .server import Console, ConsoleError, ConsoleOptions, serve

__all__ = ["Console", "ConsoleError", "ConsoleOptions", "serve"]
