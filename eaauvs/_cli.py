"""The ``eaauvs`` command line.

Exit codes: 0 the mission succeeded (or the command did what was asked),
1 the mission failed or was aborted, 2 bad input (a mission file, an
argument, a plug-in, a recording), 130 interrupted (Ctrl-C) before a mission
started or in any other command, 141 standard output closed early (as by
``| head``). Bad input is reported as a sentence, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

from ._errors import EaauvsError, MissionError

if TYPE_CHECKING:  # each command imports what it needs where it needs it: 'eaauvs --help' loads nothing heavy
    from ._mission import Mission
    from ._registry import Registry

__all__ = ["main", "build_parser"]

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
EXIT_INTERRUPTED = 130  # 128 + SIGINT: what a shell reports for a command Ctrl-C stopped
EXIT_CLOSED_PIPE = 141  # 128 + SIGPIPE: what a shell reports for `cat` when `head` stops reading


def _positive_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive, finite number of seconds, got {text!r}")
    return value


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a seed of 0 or more, got {text!r}")
    return value


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number, got {text!r}") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port from 0 to 65535, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="eaauvs", description="EAAUVS: multi-agent control for underwater vehicles.")
    p.add_argument("-v", "--verbose", action="store_true", help="debug logging, with tracebacks of agent crashes")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser("run", help="run a mission (simulated clock unless --realtime)")
    r.add_argument("mission", type=Path, help="the mission YAML file")
    r.add_argument("--record", type=Path, metavar="PATH", help="write every bus message to this MCAP file")
    r.add_argument("--seed", type=_seed, metavar="N", help="random seed (overrides environment.seed)")
    r.add_argument("--until", type=_positive_seconds, metavar="SECONDS", help="mission end time (overrides clock.until)")
    r.add_argument("--realtime", action="store_true", help="run on the wall clock instead of the simulated clock")
    r.add_argument("--listen", action="append", metavar="ENDPOINT",
                   help="Zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7447, port 0 for a free one (repeatable; "
                        "overrides network.listen; default: a free loopback port, printed at start)")
    r.add_argument("--connect", action="append", metavar="ENDPOINT",
                   help="Zenoh endpoint to connect to (repeatable; overrides network.connect)")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.add_argument("--json", action="store_true", help="print the summary as JSON")
    r.add_argument("--processes", action="store_true",
                   help="start each node of the mission's 'nodes' section as its own process on this machine, "
                        "joined over Zenoh on loopback (wall clock: give --realtime); with --connect, every node "
                        "is a client of the router there (docs/distributed.md)")

    nd = sub.add_parser("node", help="run one node of a mission's 'nodes' section: its agents (and the plant, on "
                                     "the vehicle's node), joined over Zenoh to the other nodes (wall clock)")
    nd.add_argument("mission", type=Path, help="the mission YAML file")
    nd.add_argument("--name", required=True, help="the node, as the mission's 'nodes' section names it")
    nd.add_argument("--listen", action="append", metavar="ENDPOINT",
                    help="Zenoh endpoint to listen on (repeatable; overrides network.listen; port 0: a free one)")
    nd.add_argument("--connect", action="append", metavar="ENDPOINT",
                    help="Zenoh endpoint of another node or of a router (repeatable; overrides network.connect)")
    nd.add_argument("--client", action="store_true", help="be a client of the router given with --connect "
                                                          "(routed topology), listening nowhere")
    nd.add_argument("--realtime", action="store_true", help="run a simulated-clock mission on the wall clock")
    nd.add_argument("--seed", type=_seed, metavar="N", help="random seed (overrides environment.seed)")
    nd.add_argument("--until", type=_positive_seconds, metavar="SECONDS", help="mission end time (the lead node's)")
    nd.add_argument("--record", type=Path, metavar="PATH", help="on the vehicle's node: record the mission here")
    nd.add_argument("--json", action="store_true", help="print the summary as JSON")
    nd.add_argument("--no-progress", action="store_true", help=argparse.SUPPRESS)  # a node shows no bar anyway
    nd.add_argument("--report", action="store_true", help=argparse.SUPPRESS)  # JSON lines for 'run --processes'
    nd.add_argument("--parent-pid", type=int, help=argparse.SUPPRESS)  # end with the parent

    rt = sub.add_parser("router", help="run a Zenoh router (a Zenoh session in router mode) for routed deployments")
    rt.add_argument("--listen", action="append", metavar="ENDPOINT",
                    help="endpoint to listen on (repeatable; default: a free loopback port, printed)")
    rt.add_argument("--insecure", action="store_true",
                    help="allow listening beyond loopback without TLS and authentication (a closed lab network)")

    v = sub.add_parser("validate", help="check mission files without running them")
    v.add_argument("missions", type=Path, nargs="+", metavar="FILE")

    s = sub.add_parser("schema", help="print the mission file's JSON Schema (for yaml-language-server)")
    s.add_argument("--output", "-o", type=Path, metavar="FILE", help="write to FILE instead of standard output")

    kt = sub.add_parser("key-table", help="print the README's table of bus keys and payloads, made from the code")
    kt.add_argument("--write", type=Path, metavar="FILE", help="replace the table between its markers in FILE")

    a = sub.add_parser("agents", help="list registered plug-ins and their parameter schemas")
    a.add_argument("name", nargs="?", help="show one plug-in's parameters: type, default, unit and meaning")
    a.add_argument("--json", action="store_true", help="machine-readable output")

    i = sub.add_parser("inspect", help="show a recording's channels and message counts")
    i.add_argument("recording", type=Path)
    i.add_argument("--json", action="store_true")

    lg = sub.add_parser("log", help="what the vehicle did and why, from a recording: decisions with their scores, "
                                    "the plan, safety levels, warnings")
    lg.add_argument("recording", type=Path)
    lg.add_argument("--all-events", action="store_true", help="also the info events")
    lg.add_argument("--json", action="store_true")

    ak = sub.add_parser("ack", help="acknowledge a running vehicle's latched safety responses, and print the "
                                    "envelope's answer (exit 0 acknowledged, 1 refused or no answer)")
    ak.add_argument("vehicle", help="the vehicle's name (the mission's vehicle.name)")
    ak.add_argument("--connect", action="append", metavar="ENDPOINT", required=True,
                    help="a Zenoh endpoint of the mission, as 'eaauvs run' prints it at start "
                         "(listening on ...), e.g. tcp/127.0.0.1:7447 (repeatable)")
    ak.add_argument("--limit", action="append", metavar="NAME", default=[],
                    help="a latched limit to acknowledge, e.g. max_depth (repeatable; default: every latched "
                         "limit whose condition has cleared)")
    ak.add_argument("--keys", type=Path, required=True, metavar="DIR",
                    help="the keys from 'eaauvs keys init': DIR/<role>.sign.key signs the command; DIR/ca.pem, "
                         "DIR/<role>.pem and DIR/<role>.key secure a tls/ endpoint")
    ak.add_argument("--role", default="operator", help="whose keys in DIR to use (default: operator)")
    ak.add_argument("--as", dest="signer", metavar="NAME",
                    help="the signer's name, as the mission's network.commanders gives it (default: the role)")
    ak.add_argument("--text", default="", help="a note kept with the acknowledgement")
    ak.add_argument("--timeout", type=_positive_seconds, default=10.0, metavar="SECONDS",
                    help="how long to wait for the mission, then for its answer (default 10)")

    co = sub.add_parser("console", help="serve the web operator console on 127.0.0.1: watch and command vehicles "
                                        "over Zenoh, or replay a recording")
    co.add_argument("--connect", action="append", metavar="ENDPOINT",
                    help="a Zenoh endpoint of the mission, as 'eaauvs run' prints it at start (listening on ...), "
                         "or of a router (repeatable; default tcp/127.0.0.1:7447, where only a mission that names "
                         "that port listens)")
    co.add_argument("--vehicle", action="append", metavar="ID", default=[],
                    help="show this vehicle (repeatable; default: every vehicle that appears)")
    co.add_argument("--port", type=_port, default=8470, metavar="N",
                    help="the web page's port on 127.0.0.1 (default 8470; 0 picks a free one)")
    co.add_argument("--keys", type=Path, metavar="DIR",
                    help="the keys from 'eaauvs keys init': DIR/<role>.sign.key signs the commands; DIR/ca.pem, "
                         "DIR/<role>.pem and DIR/<role>.key secure a tls/ endpoint (without: watch only)")
    co.add_argument("--role", choices=("operator", "viewer"), default="operator",
                    help="whose keys in DIR to use (default: operator; a viewer only watches)")
    co.add_argument("--as", dest="signer", metavar="NAME",
                    help="the signer's name, as the mission's network.commanders gives it (default: the role)")
    co.add_argument("--replay", type=Path, metavar="FILE.mcap", help="show a recording instead of live vehicles")
    co.add_argument("--no-browser", action="store_true", help="do not open a browser")

    ks = sub.add_parser("keys", help="make and read the certificates and signing keys of a secure deployment")
    ksub = ks.add_subparsers(dest="keys_command", required=True, metavar="ACTION")
    ki = ksub.add_parser("init", help="create a certificate authority, the vehicle's, operator's and viewer's "
                                      "TLS certificates and keys, and their command-signing keys, in DIR")
    ki.add_argument("directory", type=Path, metavar="DIR")
    ki.add_argument("--days", type=int, default=365, help="how long the certificates are valid (default 365)")
    ki.add_argument("--host", action="append", metavar="NAME", dest="hosts",
                    help="a host name or IP address the vehicle is reached at, for its certificate "
                         "(repeatable; default: localhost and 127.0.0.1; give the vehicle's own too)")
    ki.add_argument("--force", action="store_true", help="overwrite files that exist")
    kw = ksub.add_parser("show", help="what a PEM file holds, and when a certificate expires")
    kw.add_argument("files", type=Path, nargs="+", metavar="FILE")

    nw = sub.add_parser("new", help="create an installable plug-in package (an agent, a behaviour or a vehicle) "
                                    "with its entry point, a mission that uses it, a test and a README")
    nw.add_argument("kind", choices=("agent", "behaviour", "vehicle"), help="the kind of plug-in")
    nw.add_argument("name", help="its name in mission files, e.g. fouling-detector (the package: fouling_detector)")
    nw.add_argument("--dir", type=Path, metavar="DIR", help="the directory to create (default: ./NAME); it must "
                                                            "not exist yet, or be empty")

    pl = sub.add_parser("plot", help="write PNG figures from a recording (presets: the Searazor paper's figures)")
    pl.add_argument("recording", type=Path)
    pl.add_argument("--preset", action="append", metavar="NAME",
                    help="figure13, figure14, figure15 or figure16 (repeatable); default: the overview (track, "
                         "depth, attitude, speed, actuators, events) and the Searazor's detail figures")
    pl.add_argument("--mission", type=Path, metavar="FILE",
                    help="the mission file, for the plan's waypoints and region in the plan view (default: the "
                         "mission the recording holds)")
    pl.add_argument("--output", "-o", type=Path, default=Path("."), metavar="DIR",
                    help="directory for the PNG files (created if needed; default: the current directory)")

    rp = sub.add_parser("replay", help="feed a recording's sensor samples to the agents of a mission file, open loop "
                                       "on the simulated clock, and record what they publish (--compare: exit 0 "
                                       "identical to the recording, 1 different)")
    rp.add_argument("recording", type=Path)
    rp.add_argument("--agents", type=Path, required=True, metavar="FILE",
                    help="a mission file: its agents, plan and safety section are what is replayed")
    rp.add_argument("--until", type=_positive_seconds, metavar="SECONDS", help="stop before the recording's end")
    rp.add_argument("--record", type=Path, metavar="OUT.mcap",
                    help="where to record the replay (default: beside the recording, NAME.replay.mcap)")
    rp.add_argument("--compare", action="store_true",
                    help="report per key where the outputs differ from the recorded ones")
    rp.add_argument("--with-reps", action="store_true",
                    help="also feed the recorded representations of the agents the file does not run")
    rp.add_argument("--json", action="store_true", help="print the result as JSON")
    return p


def _fail(message: str, code: int = EXIT_BAD_INPUT) -> int:
    print(f"eaauvs: {message}", file=sys.stderr)
    return code


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; its exit code. Ctrl-C and a closed standard output end it quietly, at any moment."""
    try:
        try:
            return _main(argv)
        except KeyboardInterrupt:  # a mission that has started handles SIGINT itself (Runtime): this is before
            return _interrupted()
    except BrokenPipeError:
        return _closed_pipe()


def _main(argv: Sequence[str] | None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    try:
        code = _dispatch(args)
    except MissionError as exc:
        for line in exc.problems:
            print(line, file=sys.stderr)
        n = len(exc.problems)
        code = _fail(f"the mission file is invalid ({n} problem{'s' if n != 1 else ''}); nothing was started")
    except EaauvsError as exc:  # plug-ins, network settings, recordings
        code = _fail(str(exc))
    sys.stdout.flush()  # a reader that has gone shows here, not as an error at exit
    return code


def _interrupted() -> int:
    """Ctrl-C before a mission started, or in a command that runs none: one line, exit 130."""
    import signal

    try:
        signal.signal(signal.SIGINT, signal.SIG_DFL)  # another Ctrl-C while exiting ends the process at once
    except ValueError:  # not the main thread
        pass
    return _fail("interrupted", EXIT_INTERRUPTED)


def _closed_pipe() -> int:
    """The reader of standard output (or error) has gone, as ``head`` does once it has its lines: stop
    quietly, as ``cat`` would, with the status a shell gives a process SIGPIPE ended (Python's documentation,
    "Note on SIGPIPE"). What is still buffered goes to /dev/null, so that exiting raises nothing."""
    import os

    def to_devnull(stream: Any) -> None:
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), stream.fileno())
        except (OSError, ValueError):  # a stream without a file descriptor (a test's capture)
            pass

    to_devnull(sys.stdout)
    try:
        sys.stderr.flush()
    except BrokenPipeError:  # standard error was the pipe too (2>&1 | head)
        to_devnull(sys.stderr)
    return EXIT_CLOSED_PIPE


def _dispatch(args: argparse.Namespace) -> int:
    if args.command == "schema":
        return _schema(args)
    if args.command == "key-table":
        from ._key_table import command
        return command(args.write)
    if args.command == "inspect":
        return _inspect(args)
    if args.command == "plot":
        return _plot(args)
    if args.command == "ack":
        from ._ack import acknowledge
        result = acknowledge(args.vehicle, args.connect, args.keys, args.limit, args.text, args.timeout,
                             signer_name=args.signer, role=args.role)
        print(result.text, file=sys.stdout if result.ok else sys.stderr)
        return EXIT_OK if result.ok else EXIT_FAILED
    if args.command == "console":
        from ._operator_console import ConsoleOptions, serve
        return serve(ConsoleOptions(connect=args.connect or ["tcp/127.0.0.1:7447"], vehicles=args.vehicle,
                                    port=args.port, keys=args.keys, role=args.role, name=args.signer,
                                    replay=args.replay, browser=not args.no_browser))
    if args.command == "keys":
        return _keys(args)
    if args.command == "router":
        from ._router import run_router
        return run_router(args.listen, args.insecure)
    if args.command == "new":
        return _new(args)
    if args.command == "replay":
        return _replay(args)
    if args.command == "log":
        from ._missionlog import print_log
        from ._recording import summarize

        summarize(args.recording)  # a clear sentence for a missing or broken file
        return print_log(args.recording, args.json, args.all_events)
    from ._registry import Registry

    registry = Registry.from_entry_points(load_all=args.command == "agents")  # else: the plug-ins a mission uses
    if args.command == "agents":
        return _agents(registry, args)
    if args.command == "validate":
        return _validate(registry, args.missions)
    if args.command == "node":
        return _node(registry, args)
    if args.command == "run" and args.processes:
        return _run_processes(registry, args)
    return _run(registry, args)


def _schema(args: argparse.Namespace) -> int:
    from ._registry import Registry
    from ._schema import mission_schema

    text = json.dumps(mission_schema(Registry.from_entry_points()), indent=2) + "\n"
    if args.output is None:
        sys.stdout.write(text)
    else:
        try:
            args.output.write_text(text)
        except OSError as exc:
            return _fail(f"cannot write {args.output}: {exc.strerror}")
    return EXIT_OK


def _inspect(args: argparse.Namespace) -> int:
    from ._recording import format_summary, summarize

    s = summarize(args.recording)
    if args.json:
        print(json.dumps({"path": str(s.path), "messages": s.message_count, "start_ns": s.start_ns,
                          "end_ns": s.end_ns, "complete": s.complete,
                          "channels": [{"topic": c.topic, "schema": c.schema_name, "count": c.count, "origin": c.origin}
                                       for c in s.channels]}, indent=2))
    else:
        print(format_summary(s))
    return EXIT_OK


def _keys(args: argparse.Namespace) -> int:
    from . import _pki as pki

    if args.keys_command == "init":
        hosts = tuple(args.hosts) if args.hosts else ("localhost", "127.0.0.1")
        files = pki.init_keys(args.directory, days=args.days, hosts=hosts, force=args.force)
        for f in files:
            print(f)
        print(f"copy ca.pem, vehicle.* and the commanders' *.sign.pub to the vehicle; ca.pem, operator.* (or "
              f"viewer.*) to the console's computer; keep ca.key offline", file=sys.stderr)
        return EXIT_OK
    for i, path in enumerate(args.files):
        if i:
            print()
        print(pki.describe(path))
    return EXIT_OK


def _new(args: argparse.Namespace) -> int:
    from ._scaffold import create

    scaffold, files = create(args.kind, args.name, args.dir)
    print(f"created the {scaffold.kind} plug-in {scaffold.name!r} ({scaffold.group}), class {scaffold.cls} of "
          f"distribution {scaffold.dist}, in {scaffold.directory}:")
    for f in files:
        print(f"  {f}")
    print(f"next: cd {scaffold.directory} && pip install -e . && pytest", file=sys.stderr)
    return EXIT_OK


def _replay(args: argparse.Namespace) -> int:
    from ._replay import replay_command

    return replay_command(args.recording, args.agents, until=args.until, record=args.record, compare=args.compare,
                          with_reps=args.with_reps, as_json=args.json)


def _plot(args: argparse.Namespace) -> int:
    from ._plot import (PRESETS, PlotError, chart_of, faults_of, load_signals, mission_of, plot_preset,
                       plot_recording, prepare_output)
    from ._registry import Registry

    try:
        unknown = [n for n in args.preset or [] if n not in PRESETS]
        if unknown:
            raise PlotError(f"there is no preset {unknown[0]!r}; the presets are: {', '.join(PRESETS)}")
        signals = load_signals(args.recording)
        out = prepare_output(args.output)
        if args.preset:
            files = [plot_preset(signals, n, out) for n in args.preset]
        else:
            registry = Registry.from_entry_points() if args.mission or "mission_json" in signals.metadata else None
            try:
                mission, source = mission_of(signals, args.mission, registry)
            except MissionError as exc:
                for line in exc.problems:
                    print(line, file=sys.stderr)
                return _fail(f"cannot draw the plan from {args.mission}: the mission file is invalid")
            chart = chart_of(signals, mission, registry)
            if chart is None:
                print(f"eaauvs: note: the plan view shows the track only: {source}; give the mission with "
                      f"--mission FILE for its waypoints and region", file=sys.stderr)
            name = mission.name if mission is not None else signals.metadata.get("mission", "")
            title = (f"{name} ({mission.vehicle.type}): {args.recording.name}" if mission is not None
                     else f"{name}: {args.recording.name}" if name else args.recording.name)
            files = plot_recording(signals, out, chart, title, faults_of(mission))
    except PlotError as exc:
        return _fail(str(exc))
    for f in files:
        print(f)
    return EXIT_OK


def _agents(registry: Registry, args: argparse.Namespace) -> int:
    from ._registry import GROUPS

    if args.name:
        found = [p for g in GROUPS for p in registry.all(g) if p.name == args.name]
        if not found:
            names = sorted({p.name for g in GROUPS for p in registry.all(g)})
            return _fail(f"no plug-in is named {args.name!r}; registered: {', '.join(names)}")
        if args.json:
            out = {f"{p.group}/{p.name}": {"origin": p.origin, "summary": p.summary(),
                                           "params": p.params_model.model_json_schema() if p.params_model else None}
                   for p in found}
            print(json.dumps(out, indent=2))
        else:
            _print_params(found)
        return EXIT_OK
    if args.json:
        print(json.dumps({g: {p.name: {"origin": p.origin, "summary": p.summary(),
                                       "loop": getattr(p.obj, "loop", None),
                                       **({"uses": dict(p.obj.uses), "proposes": list(p.obj.proposes)}
                                          if g == "behaviours" else {}),
                                       "params": p.params_model.model_json_schema() if p.params_model else None}
                              for p in registry.all(g)} for g in GROUPS}, indent=2))
        return EXIT_OK
    for group in GROUPS:
        print(f"{group}:")
        plugins = registry.all(group)
        if not plugins:
            print("  (none)")
        for p in plugins:
            fields = ", ".join(p.params_model.model_fields) if p.params_model else ""
            loop = getattr(p.obj, "loop", None)
            loop_text = f" [{loop if isinstance(loop, str) else f'{loop:g} Hz'}]" if loop is not None else ""
            print(f"  {p.name}{loop_text}: {p.summary()}")
            if group == "behaviours":
                uses = ", ".join(f"{k} {w:g}" for k, w in p.obj.uses.items())
                print(f"      uses: {uses or 'nothing'}; proposes: {', '.join(p.obj.proposes)}")
            if fields:
                print(f"      params: {fields}")
    print("\n'eaauvs agents NAME' shows a plug-in's parameters: type, default, unit and meaning of each.")
    return EXIT_OK


def _print_params(plugins: list[Any]) -> None:
    """Each plug-in's summary and origin, then its parameters as a table (wrapped to a terminal's width)."""
    import shutil

    from ._params_table import format_table, parameter_rows

    width = shutil.get_terminal_size().columns if sys.stdout.isatty() else None
    for i, p in enumerate(plugins):
        if i:
            print()
        print(f"{p.name} ({p.group}): {p.summary()}".rstrip(": "))
        print(f"  {p.origin}")
        rows = parameter_rows(p.params_model) if p.params_model is not None else []
        print()
        print(format_table(rows, width) if rows else "no parameters")
    if any(p.params_model is not None for p in plugins):
        print("\n'--json' prints the parameters' JSON Schema.")


def _agents_run(mission: Mission, registry: Registry) -> tuple[int, list[str]]:
    """How many agents the mission runs, and the names of those it adds to the listed ones (as the runtime does:
    a decision agent unless a listed one takes the plan, the interface and the safety envelope)."""
    from ._mission import added_agents

    added = added_agents(mission, registry)
    return len(mission.agents) + len(added), added


def _load(path: Path, registry: Registry) -> Mission:
    """Load a mission; print the preflight warnings it allows, each a positioned sentence."""
    from ._mission import load_mission

    warnings: list[str] = []
    try:
        return load_mission(path, registry, warnings)
    finally:
        for line in warnings:
            print(line, file=sys.stderr)


def _validate(registry: Registry, paths: list[Path]) -> int:
    bad = 0
    for path in paths:
        try:
            mission = _load(path, registry)
        except MissionError as exc:
            bad += 1
            for line in exc.problems:
                print(line, file=sys.stderr)
            continue
        n, added = _agents_run(mission, registry)
        extra = f", with {', '.join(added)}" if added else ""
        print(f"{path}: valid mission '{mission.name}' ({mission.vehicle.type}, {n} agent{'s' if n != 1 else ''}"
              f"{extra})")
    if bad:
        return _fail(f"{bad} of {len(paths)} mission file{'s' if len(paths) != 1 else ''} "
                     f"{'are' if bad != 1 else 'is'} invalid")
    return EXIT_OK


def _run(registry: Registry, args: argparse.Namespace) -> int:
    from ._terminal import ProgressDisplay, format_result  # rich is only needed to run

    mission = _load(args.mission, registry)
    if args.record is not None and args.record.is_dir():
        return _fail(f"--record {args.record} is a directory; give a file path such as {args.record}/run.mcap")
    import inspect

    from ._jit import announce_compilation
    from ._event_loop import run as run_loop
    from ._runtime import Runtime

    announce_compilation()  # a cold numba cache (a fresh clone's first run) says so as it starts compiling

    def started(rt: Runtime) -> None:
        where = f", listening on {', '.join(rt.listening)}" if rt.listening else ""  # for a console or 'eaauvs ack'
        print(f"eaauvs: mission '{mission.name}' started ({'wall' if rt.realtime else 'simulated'} clock){where}",
              file=sys.stderr, flush=True)

    display = ProgressDisplay(enabled=not args.no_progress and sys.stderr.isatty(), title=mission.name,
                              until=mission.clock.until if args.until is None else args.until)
    runtime = Runtime(mission, registry, seed=args.seed, until=args.until, realtime=args.realtime or None,
                      record=args.record, listen=args.listen, connect=args.connect,
                      on_progress=display.update if display.enabled else None,
                      on_started=started)
    mission_run = runtime.run()
    try:
        with display:
            result = run_loop(mission_run)
            display.finish(result)
    except OSError as exc:
        return _fail(f"cannot run the mission: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), EXIT_FAILED)
    finally:
        if inspect.getcoroutinestate(mission_run) == inspect.CORO_CREATED:  # interrupted before the loop ran it
            mission_run.close()
    if args.json:
        print(json.dumps(result_json(result), indent=2))
    else:
        print(format_result(result))
    return EXIT_OK if result.status == "succeeded" else EXIT_FAILED


def _distributed(mission: Mission, args: argparse.Namespace, what: str) -> str | None:
    """Why ``mission`` cannot run as nodes with these arguments (a sentence), or None."""
    from ._nodes import SIMULATED_ACROSS_PROCESSES

    if not mission.nodes:
        return (f"{args.mission}: {what} needs a 'nodes' section in the mission, naming which process runs which "
                "agents (docs/distributed.md)")
    if mission.clock.mode == "simulated" and not args.realtime:
        return f"{args.mission}: clock.mode: {SIMULATED_ACROSS_PROCESSES}"
    return None


def _node(registry: Registry, args: argparse.Namespace) -> int:
    from ._terminal import format_result
    from ._processes import die_with_parent, run_node

    if args.parent_pid is not None:
        die_with_parent(args.parent_pid)
    mission = _load(args.mission, registry)
    problem = _distributed(mission, args, "'eaauvs node'")
    if problem:
        return _fail(problem)
    if args.client and not args.connect:
        return _fail("--client needs --connect ENDPOINT, the router's endpoint")
    from ._nodes import lead_node

    if args.record is not None and mission.nodes and args.name in mission.nodes and args.name != lead_node(mission):
        return _fail(f"--record: node {args.name!r} records nothing; the vehicle's node "
                     f"({lead_node(mission)!r}) records the whole mission, give --record there")
    result, emit = run_node(mission, registry, args.name, seed=args.seed, until=args.until, record=args.record,
                            listen=args.listen, connect=args.connect, client=args.client, report=args.report)
    if args.report:
        emit({"event": "result", "node": args.name, "result": result_json(result)})
    elif args.json:
        print(json.dumps(result_json(result), indent=2))
    else:
        print(format_result(result))
    return EXIT_OK if result.status == "succeeded" else EXIT_FAILED


def _run_processes(registry: Registry, args: argparse.Namespace) -> int:
    from ._terminal import ProgressDisplay, format_result
    from ._event_loop import run as run_loop
    from ._processes import run_processes

    mission = _load(args.mission, registry)
    problem = _distributed(mission, args, "--processes")
    if problem:
        return _fail(problem)
    if args.listen:
        return _fail("--listen names one endpoint, and --processes starts several nodes: each listens on a free "
                     "loopback port of its own (or give --connect ROUTER for a routed deployment)")
    if args.record is not None and args.record.is_dir():
        return _fail(f"--record {args.record} is a directory; give a file path such as {args.record}/run.mcap")
    display = ProgressDisplay(enabled=not args.no_progress and sys.stderr.isatty(), title=mission.name,
                              until=mission.clock.until if args.until is None else args.until)
    with display:
        result = run_loop(run_processes(args.mission, mission, seed=args.seed, until=args.until, record=args.record,
                                        connect=args.connect, verbose=args.verbose,
                                        on_progress=display.update if display.enabled else None))
        display.finish(result)
    if args.json:
        print(json.dumps(result_json(result), indent=2))
    else:
        print(format_result(result))
    return EXIT_OK if result.status == "succeeded" else EXIT_FAILED


def result_json(result: Any) -> dict[str, Any]:
    return {
        "mission": result.mission, "status": result.status, "reasons": result.reasons,
        "sim_time_s": result.sim_time, "wall_time_s": result.wall_time,
        "real_time_factor": result.real_time_factor, "deadline_misses": result.deadline_misses,
        "events": result.events, "recorded": result.recorded, "listen": result.listen,
        "record_path": str(result.record_path) if result.record_path else None,
        "criteria": [{"name": c.name, "passed": c.passed, "evaluated": c.evaluated, "detail": c.detail}
                     for c in result.criteria],
        "agents": [vars(a) for a in result.agents], "stalls": list(getattr(result, "stalls", [])),
    }


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
