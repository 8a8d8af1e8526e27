"""The command line as someone at a terminal meets it: a reader that stops reading, Ctrl-C at any moment, a
plug-in's parameters as a table, the progress bar, criteria a short run never reached, and the paths a mission
file names. Every test runs ``python -m eaauvs`` as a real process."""

from __future__ import annotations

import fcntl
import json
import os
import pty
import re
import signal
import struct
import subprocess
import sys
import termios
import threading
from pathlib import Path

import pytest
import yaml

from conftest import MISSIONS, REPO, endpoint, run_cli
from eaauvs._params_table import split_unit
from eaauvs.testing import load

DEFAULT = (MISSIONS / "default.yaml").read_text()


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "eaauvs", *args]


# -- a closed pipe -------------------------------------------------------------------------------------------


def test_a_reader_that_has_gone_ends_the_command_quietly_with_141():
    """`eaauvs agents safety-envelope | true`: standard output is a pipe nobody reads any more."""
    read, write = os.pipe()
    os.close(read)
    try:
        proc = subprocess.run(cli("agents", "safety-envelope"), stdout=write, stderr=subprocess.PIPE, text=True,
                              cwd=REPO, stdin=subprocess.DEVNULL, timeout=120)
    finally:
        os.close(write)
    assert (proc.returncode, proc.stderr) == (141, "")


def test_head_stopping_after_a_line_ends_the_command_quietly_with_141():
    """`eaauvs agents --json | head -1`: the output (a quarter of a megabyte) is far more than a pipe holds, so
    the command is still writing when the reader goes."""
    proc = subprocess.Popen(cli("agents", "--json"), stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=REPO,
                            stdin=subprocess.DEVNULL)
    try:
        assert proc.stdout is not None and proc.stdout.readline() == b"{\n"
        proc.stdout.close()
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert (proc.returncode, err.decode()) == (141, "")


# -- Ctrl-C ----------------------------------------------------------------------------------------------------

IMPORTED = "import time:"  # python -X importtime: one line on standard error as each module has been imported


def interrupt(args: list[str], moment: re.Pattern[str]) -> tuple[int, str, list[str]]:
    """Run the command with ``-X importtime`` and send it SIGINT as soon as a line of standard error matches
    ``moment``: (exit code, standard output, the lines of standard error that are not import times)."""
    proc = subprocess.Popen([sys.executable, "-X", "importtime", "-m", "eaauvs", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=REPO, stdin=subprocess.DEVNULL)
    assert proc.stderr is not None
    before: list[str] = []
    try:
        for line in proc.stderr:
            before.append(line)
            if moment.search(line):
                proc.send_signal(signal.SIGINT)
                break
        else:
            pytest.fail(f"the command ended (exit {proc.wait()}) before {moment.pattern!r}:\n{''.join(before)}")
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    lines = [line.rstrip("\n") for line in before + err.splitlines(keepends=True)]
    assert not any("Traceback" in line or "KeyboardInterrupt" in line for line in lines), "\n".join(lines)
    return proc.returncode, out, [line for line in lines if not line.startswith(IMPORTED)]


def module(name: str) -> re.Pattern[str]:
    return re.compile(rf"^{IMPORTED}.*\|\s*{re.escape(name)}\s*$")


RUN = ["run", "missions/default.yaml", "--realtime", "--until", "600", "--no-progress"]

# Moments before the mission is loaded: nothing has started, so one line and 130. (Before the first of them the
# interpreter itself is starting, and a Ctrl-C is Python's to answer.)
EARLY = {
    "right after start: the command line importing": module("eaauvs._errors"),
    "the command line imported": module("eaauvs._cli"),
    "the plug-in registry imported": module("eaauvs._registry"),
}
# Moments from loading the mission on: the runtime may have taken SIGINT over by the time it lands.
LATER = {
    "loading the mission file": module("eaauvs._mission"),
    "checking it (preflight)": module("eaauvs.preflight"),
    "the runtime imported, about to start": module("eaauvs._runtime"),
}


@pytest.mark.parametrize("moment", list(EARLY.values()), ids=list(EARLY))
def test_ctrl_c_while_the_command_loads_prints_one_line_and_exits_130(moment):
    code, out, err = interrupt([*RUN, "--listen", endpoint()], moment)
    assert (code, out, err) == (130, "", ["eaauvs: interrupted"])


@pytest.mark.parametrize("moment", list(LATER.values()), ids=list(LATER))
def test_ctrl_c_while_a_mission_loads_or_sets_up_is_one_line_or_an_aborted_run(moment):
    """Until the runtime starts, as while the command loads; from then on the runtime's own answer (README:
    the agents' safe states, the recording finished, ABORTED, exit 1)."""
    code, out, err = interrupt([*RUN, "--listen", endpoint()], moment)
    if "ABORTED" in out:
        assert code == 1 and "interrupted by SIGINT" in out, out
    else:
        assert (code, out, err) == (130, "", ["eaauvs: interrupted"])


@pytest.mark.mission
def test_ctrl_c_while_a_mission_runs_aborts_it_with_exit_1():
    code, out, err = interrupt([*RUN, "--listen", endpoint()], re.compile(r"^eaauvs: mission 'default' started"))
    assert code == 1 and "ABORTED" in out and "interrupted by SIGINT" in out, out


def test_ctrl_c_in_a_command_that_runs_no_mission_exits_130():
    code, out, err = interrupt(["validate", "missions/default.yaml"], module("eaauvs._mission"))
    assert (code, out, err) == (130, "", ["eaauvs: interrupted"])


# -- a plug-in's parameters ------------------------------------------------------------------------------------


def table(text: str) -> dict[str, dict[str, str]]:
    """The rows of the first parameter table in ``text``, by parameter, each cell by its column's heading."""
    lines = text.splitlines()
    head = next(i for i, line in enumerate(lines) if line.startswith("parameter "))
    starts = [m.start() for m in re.finditer(r"\S+", lines[head])]
    names = lines[head].split()
    rows = {}
    for line in lines[head + 1:]:
        if not line.strip():
            break
        cells = [line[a:b].strip() for a, b in zip(starts, starts[1:] + [None])]
        rows[cells[0]] = dict(zip(names, cells))
    return rows


def test_agents_name_shows_each_parameter_with_its_type_default_unit_and_description():
    proc = run_cli("agents", "safety-envelope")
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    assert proc.stdout.startswith("safety-envelope (agents): ")
    rows = table(proc.stdout)
    assert {k: rows["max_depth"][k] for k in ("type", "default", "unit")} == {
        "type": "mapping | number > 0 | null", "default": "null", "unit": "m"}
    assert rows["max_depth"]["description"].startswith("maximum depth")
    assert rows["max_depth.limit_m"]["type"] == "number > 0"
    assert rows["max_depth.limit_m"]["default"] == "required"
    assert rows["max_depth.limit_m"]["unit"] == "m"
    assert rows["max_depth.response"]["type"] == "hold | surface | all_stop"
    assert rows["max_depth.warn_m"]["description"].startswith("warn beyond it")  # "m; warn beyond it ..."
    assert {k: rows["battery.low_soc"][k] for k in ("type", "default", "unit")} == {
        "type": "number in (0, 1]", "default": "0.2", "unit": "fraction"}
    assert rows["region.north_m"]["type"] == "[number, number] | null"
    assert rows["operator_link_timeout"]["unit"] == "s"
    assert rows["hold_speed_m_s"]["unit"] == "m/s"
    assert "{" not in proc.stdout.split("\n\n")[1]  # no JSON Schema


def test_agents_name_shows_a_vehicles_units_and_lists_of_models_as_dotted_names():
    rows = table(run_cli("agents", "openrov").stdout)
    assert rows["mass"]["unit"] == "kg" and rows["mass"]["default"] == "2.6"
    assert rows["inertia"]["unit"] == "kg m^2"
    assert rows["linear_damping"]["unit"] == "N s/m, N m s/rad"
    assert rows["initial.nu"]["type"] == "[number x 6]"
    rows = table(run_cli("agents", "decision").stdout)
    assert rows["plan.tasks[].behaviours[].type"]["default"] == "required"
    assert rows["plan.tasks[].until.time"]["unit"] == "s"


def test_agents_name_json_is_the_parameters_json_schema():
    proc = run_cli("agents", "safety-envelope", "--json")
    assert proc.returncode == 0, proc.stderr
    schema = json.loads(proc.stdout)["agents/safety-envelope"]["params"]
    assert "max_depth" in schema["properties"] and "MaxDepth" in schema["$defs"]


@pytest.mark.parametrize("description, unit, rest", [
    ("s; older representations are not used", "s", "older representations are not used"),
    ("m, the depth held when no setpoint is in force", "m", "the depth held when no setpoint is in force"),
    ("m below the surface: beyond it", "m", "m below the surface: beyond it"),
    ("N per m of depth error", "N per m", "N per m of depth error"),
    ("rad per (rad/s), on the measured angle", "rad per (rad/s)", "on the measured angle"),
    ("N s/m, N m s/rad (assumed)", "N s/m, N m s/rad", "(assumed)"),
    ("m/s^2; the largest", "m/s^2", "the largest"),
    ("1/s, turn rate per rad of heading error", "1/s", "turn rate per rad of heading error"),
    ("Ixx Iyy Izz about the CG, kg m^2 (assumed)", "kg m^2", "Ixx Iyy Izz about the CG, kg m^2 (assumed)"),
    ("m, W, track between the wheel mid-planes", "m", "W, track between the wheel mid-planes"),
    ("mean DN of the frame", "", "mean DN of the frame"),
    ("a mass of 5 kg", "", "a mass of 5 kg"),
])
def test_a_unit_is_read_off_a_description(description, unit, rest):
    assert split_unit(description) == (unit, rest)


# -- the progress bar -----------------------------------------------------------------------------------------


@pytest.mark.mission
def test_the_progress_bar_shows_the_end_time_from_its_first_frame_and_ends_at_the_end():
    """On a terminal (a pseudo-terminal as standard error), every frame reads 'simulated/end s': the end is
    the mission's own from the first frame, and the last frame is the end."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 120, 0, 0))
    env = {k: v for k, v in os.environ.items() if k not in ("NO_COLOR", "COLUMNS", "LINES")}
    env["TERM"] = "xterm-256color"
    proc = subprocess.Popen(cli("run", "missions/default.yaml", "--until", "10", "--listen", endpoint()),
                            stdout=subprocess.PIPE, stderr=slave, stdin=subprocess.DEVNULL, cwd=REPO, env=env)
    os.close(slave)
    screen = bytearray()

    def read() -> None:
        while True:
            try:
                chunk = os.read(master, 65536)
            except OSError:  # EIO: the process has closed the terminal
                return
            if not chunk:
                return
            screen.extend(chunk)

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        out, _ = proc.communicate(timeout=120)
        reader.join(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        os.close(master)
    text = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", screen.decode(errors="replace"))
    frames = re.findall(r"(\d+\.\d)/(\d+\.\d) s x\d+ real time", text)
    assert frames, text
    assert {total for _, total in frames} == {"10.0"}, frames
    assert frames[0] == ("0.0", "10.0") and frames[-1] == ("10.0", "10.0"), frames
    assert b"duration   10.00 s simulated" in out


# -- criteria a short run never reached -----------------------------------------------------------------------


@pytest.mark.mission
def test_a_criterion_whose_window_the_run_never_reached_is_not_evaluated_and_the_mission_fails(tmp_path):
    mission = tmp_path / "short.yaml"
    mission.write_text(DEFAULT.split("success:")[0] + """success:
  - {name: never deeper than 10 m, truth: z, max: 10, from: 2, to: 20}
  - {name: no crash late on, event: agent.crashed, max: 0, from: 30}
  - {name: holds 5 m depth, truth: z, min: 4.7, max: 5.3, from: 30}
""")
    proc = run_cli("run", str(mission), "--until", "5", "--listen", endpoint(), "--json", "--no-progress")
    assert proc.returncode == 1, proc.stderr
    result = json.loads(proc.stdout)
    assert result["status"] == "failed"
    partly, event, never = result["criteria"]
    assert partly == {"name": "never deeper than 10 m", "passed": True, "evaluated": True,
                      "detail": partly["detail"]}
    assert partly["detail"].endswith("(the run ended at t=5 s, before the window's end at t=20 s)")
    for c in (event, never):
        assert (c["passed"], c["evaluated"]) == (False, False)
        assert c["detail"] == "not evaluated: the run ended at t=5 s, before the window from t=30 s"
    assert result["reasons"] == [
        "criterion 'no crash late on' not evaluated: the run ended at t=5 s, before the window from t=30 s",
        "criterion 'holds 5 m depth' not evaluated: the run ended at t=5 s, before the window from t=30 s"]
    text = run_cli("run", str(mission), "--until", "5", "--listen", endpoint(), "--no-progress")
    assert ("criterion  [FAIL] holds 5 m depth: not evaluated: the run ended at t=5 s, before the window from "
            "t=30 s") in text.stdout.splitlines()


# -- paths in a mission file ----------------------------------------------------------------------------------


@pytest.mark.mission
def test_record_in_a_mission_file_is_taken_from_the_files_directory_and_record_from_the_current(tmp_path):
    (tmp_path / "missions").mkdir()
    (tmp_path / "missions" / "m.yaml").write_text(DEFAULT + "record: runs/m.mcap\n")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    args = ("run", "../missions/m.yaml", "--until", "1", "--listen", endpoint(), "--json", "--no-progress")
    proc = run_cli(*args, cwd=elsewhere)
    assert proc.returncode == 1, proc.stderr  # the criteria's windows open at 30 s
    assert json.loads(proc.stdout)["record_path"] == "../missions/runs/m.mcap"
    assert (tmp_path / "missions" / "runs" / "m.mcap").stat().st_size > 0
    assert not (elsewhere / "runs").exists()
    proc = run_cli(*args, "--record", "here.mcap", cwd=elsewhere)
    assert json.loads(proc.stdout)["record_path"] == "here.mcap"
    assert (elsewhere / "here.mcap").stat().st_size > 0


def test_a_key_a_mission_file_names_is_found_from_any_directory(tmp_path, keys):
    (tmp_path / "missions" / "keys").mkdir(parents=True)
    (tmp_path / "missions" / "keys" / "operator.sign.pub").write_bytes((keys / "operator.sign.pub").read_bytes())
    mission = tmp_path / "missions" / "m.yaml"
    mission.write_text(DEFAULT.replace("network:\n", "network:\n  commanders:\n"
                                       "    - {name: pilot, role: operator, public_key: keys/operator.sign.pub}\n"))
    proc = run_cli("validate", str(mission), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (tmp_path / "missions" / "keys" / "operator.sign.pub").unlink()
    proc = run_cli("validate", "missions/m.yaml", cwd=tmp_path)
    assert proc.returncode == 2 and "missions/keys/operator.sign.pub" in proc.stderr, proc.stderr


def test_a_mission_made_in_code_keeps_its_paths_from_the_current_directory(tmp_path):
    """eaauvs.testing.load writes a mapping to a temporary file to check it: its paths are still the program's."""
    tree = {**yaml.safe_load(DEFAULT), "record": "runs/m.mcap"}
    assert load(tree).record.path == Path("runs/m.mcap")
    assert load(tree, directory=tmp_path).record.path == Path("runs/m.mcap")
