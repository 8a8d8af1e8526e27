"""``eaauvs.testing``: a pytest plug-in for testing missions, agents and behaviours.

Installed with EAAUVS and registered under the ``pytest11`` entry point, so its fixtures are there in
every test of an environment where EAAUVS is installed:

- ``eaauvs_mission``: run a mission headless inside the test, on the simulated clock, with a real Zenoh
  session on a free loopback port (no multicast scouting, connected to nothing), recorded to the test's
  ``tmp_path``; it returns a :class:`MissionRun` to assert on (events, representations, decisions,
  setpoints, actuator commands, truth);
- ``eaauvs_replay``: replay a recording into agents, open loop, and compare their outputs with the
  recorded ones (:mod:`eaauvs._replay`);
- ``eaauvs_registry``: the installed plug-ins, loaded once per session.

And the helpers to build what they run: :func:`mission` (a validated mission in code), :func:`agent`,
:func:`task`, :func:`behaviour`, :func:`fault` (fault injection) and :func:`with_faults`. See
``docs/testing.md``.
"""

from ._build import (TEST_LISTEN, agent, behaviour, fault, load, mission, registry_with, task, to_yaml, with_faults,
                     write_mission)
from ._fixtures import MissionRunner, Replayer, eaauvs_mission, eaauvs_registry, eaauvs_replay
from ._replay import assert_differs, assert_identical, replay, replay_async
from ._run import MissionRun, Sample, assert_within, prepare, run, run_async

__all__ = [
    "MissionRun", "MissionRunner", "Replayer", "Sample", "TEST_LISTEN", "agent", "assert_differs",
    "assert_identical", "assert_within", "behaviour", "eaauvs_mission", "eaauvs_registry", "eaauvs_replay", "fault",
    "load", "mission", "prepare", "registry_with", "replay", "replay_async", "run", "run_async", "task", "to_yaml",
    "with_faults", "write_mission",
]
