"""Tests for eaauvs._yamlsource: safe YAML loading and positioned error messages."""

from __future__ import annotations

import pathlib
from typing import Annotated, Literal, Union

import pydantic
import pytest
from pydantic import BaseModel, ConfigDict, Field

from eaauvs._yamlsource import (
    MAX_FILE_BYTES,
    MissionSourceError,
    SourceMap,
    format_validation_errors,
    load_yaml,
    render_loc,
)


def write(tmp_path: pathlib.Path, text: str, name: str = "m.yaml") -> pathlib.Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def load_error(path: pathlib.Path) -> MissionSourceError:
    with pytest.raises(MissionSourceError) as info:
        load_yaml(path)
    return info.value


MISSION = """\
name: demo
# a comment
agents:
  - id: a1
    params:
      kp: 1.5
      ki: 0.1
  - id: a2
    params: {kp: 2, ki: 3}
waypoints: [[0, 0], [10, 5]]
"""


# ---------------------------------------------------------------- positions


def test_positions_of_nested_keys_and_list_items(tmp_path: pathlib.Path) -> None:
    data, source = load_yaml(write(tmp_path, MISSION))
    assert data["agents"][1]["params"] == {"kp": 2, "ki": 3}
    assert source.position(()) == (1, 1)
    assert source.position(("name",)) == (1, 1)
    assert source.position(("agents",)) == (3, 1)
    assert source.position(("agents", 0)) == (4, 5)
    assert source.position(("agents", 0, "params", "kp")) == (6, 7)
    assert source.position(("agents", 0, "params", "ki")) == (7, 7)
    assert source.position(("agents", 1, "id")) == (8, 5)
    assert source.position(("agents", 1, "params", "ki")) == (9, 21)
    assert source.position(("waypoints", 1)) == (10, 21)
    assert source.position(("waypoints", 1, 1)) == (10, 26)


def test_position_falls_back_to_longest_known_prefix(tmp_path: pathlib.Path) -> None:
    _, source = load_yaml(write(tmp_path, MISSION))
    assert source.position(("agents", 0, "params", "kd")) == (5, 5)
    assert source.position(("agents", 0, "pid", "kp")) == (4, 5)
    assert source.position(("nope", 3)) == (1, 1)
    assert ("agents", 0, "params") in source
    assert ("agents", 7) not in source
    assert () in source


def test_source_map_default_is_empty() -> None:
    assert SourceMap().position(("a", 1)) == (1, 1)


def test_top_level_value_returned_as_is(tmp_path: pathlib.Path) -> None:
    data, _ = load_yaml(write(tmp_path, "- 1\n- two\n"))
    assert data == [1, "two"]
    data, _ = load_yaml(write(tmp_path, "null\n"))
    assert data is None


def test_aliases_map_to_the_anchored_value(tmp_path: pathlib.Path) -> None:
    text = "base: &b {kp: 1}\nother: *b\n"
    data, source = load_yaml(write(tmp_path, text))
    assert data["other"] == {"kp": 1}
    assert source.position(("other",)) == (2, 1)
    assert source.position(("other", "kp")) == (1, 11)


def test_alias_expansion_is_capped(tmp_path: pathlib.Path) -> None:
    lines = ['l0: &l0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, 8):
        refs = ", ".join([f"*l{i - 1}"] * 9)
        lines.append(f"l{i}: &l{i} [{refs}]")
    err = load_error(write(tmp_path, "\n".join(lines) + "\n"))
    assert "aliases expand to too many values" in err.message


def test_recursive_alias_refused(tmp_path: pathlib.Path) -> None:
    err = load_error(write(tmp_path, "a: &x [1, *x]\n"))
    assert err.line == 1
    assert "contains it" in err.message


# ---------------------------------------------------------------- refusals


def test_duplicate_key_top_level(tmp_path: pathlib.Path) -> None:
    path = write(tmp_path, "name: a\nrate: 1\nother: 2\n\nrate: 3\n")
    err = load_error(path)
    assert (err.line, err.column) == (5, 1)
    assert err.message == "duplicate key 'rate' (first defined on line 2)"
    assert str(err) == f"{path}:5:1: duplicate key 'rate' (first defined on line 2)"


def test_duplicate_key_nested(tmp_path: pathlib.Path) -> None:
    text = "agents:\n  - id: a\n    params:\n      rate: 1\n      kp: 2\n      rate: 5\n"
    err = load_error(write(tmp_path, text))
    assert (err.line, err.column) == (6, 7)
    assert err.message == "duplicate key 'rate' (first defined on line 4)"


def test_duplicate_key_in_flow_mapping(tmp_path: pathlib.Path) -> None:
    err = load_error(write(tmp_path, "a: 1\nb: {x: 1, y: 2, x: 3}\n"))
    assert (err.line, err.column) == (2, 17)
    assert "duplicate key 'x' (first defined on line 2)" == err.message


def test_same_key_in_different_mappings_is_fine(tmp_path: pathlib.Path) -> None:
    data, _ = load_yaml(write(tmp_path, "a: {x: 1}\nb: {x: 2}\n"))
    assert data == {"a": {"x": 1}, "b": {"x": 2}}


def test_python_tag_refused_and_not_executed(tmp_path: pathlib.Path) -> None:
    marker = tmp_path / "pwned"
    text = f'ok: 1\nbad: !!python/object/apply:os.system ["touch {marker}"]\n'
    err = load_error(write(tmp_path, text))
    assert not marker.exists()
    assert (err.line, err.column) == (2, 6)
    assert err.message == ("the tag '!!python/object/apply:os.system' is not allowed; "
                           "mission files use plain YAML")


def test_python_object_tag_refused(tmp_path: pathlib.Path) -> None:
    err = load_error(write(tmp_path, "a:\n  b: !!python/object:os.system {}\n"))
    assert err.line == 2
    assert "'!!python/object:os.system' is not allowed" in err.message


def test_local_tag_refused(tmp_path: pathlib.Path) -> None:
    err = load_error(write(tmp_path, "a: 1\nb: !foo bar\n"))
    assert (err.line, err.column) == (2, 4)
    assert err.message == "the tag '!foo' is not allowed; mission files use plain YAML"


def test_standard_explicit_tags_allowed(tmp_path: pathlib.Path) -> None:
    data, _ = load_yaml(write(tmp_path, "a: !!str 12\nb: !!float 3\n"))
    assert data == {"a": "12", "b": 3.0}


def test_bad_value_for_standard_tag(tmp_path: pathlib.Path) -> None:
    err = load_error(write(tmp_path, "a: 1\nb: !!int abc\n"))
    assert (err.line, err.column) == (2, 4)
    assert "cannot be read as !!int" in err.message


def test_merge_keys_refused(tmp_path: pathlib.Path) -> None:
    text = "base: &b {kp: 1}\nagent:\n  <<: *b\n  ki: 2\n"
    err = load_error(write(tmp_path, text))
    assert (err.line, err.column) == (3, 3)
    assert "merge keys ('<<') are not supported" in err.message


def test_complex_key_refused(tmp_path: pathlib.Path) -> None:
    err = load_error(write(tmp_path, "? [a, b]\n: 1\n"))
    assert err.line == 1
    assert "mapping key must be a plain value" in err.message


def test_syntax_error_has_right_line(tmp_path: pathlib.Path) -> None:
    path = write(tmp_path, "name: demo\nagents:\n  - id: a\n    kp: 1: 2\n")
    err = load_error(path)
    assert (err.line, err.column) == (4, 10)
    assert err.message == "YAML syntax error: mapping values are not allowed here"
    assert str(err).startswith(f"{path}:4:10: YAML syntax error")


def test_parser_error_mentions_context(tmp_path: pathlib.Path) -> None:
    err = load_error(write(tmp_path, "a: [1, 2\nb: 3\n"))
    assert err.line == 2
    assert err.message.startswith("YAML syntax error: ")
    assert "flow sequence, which starts on line 1" in err.message


def test_multiple_documents_refused(tmp_path: pathlib.Path) -> None:
    err = load_error(write(tmp_path, "a: 1\n---\nb: 2\n"))
    assert err.line == 2
    assert "more than one YAML document" in err.message


@pytest.mark.parametrize("text", ["", "\n\n", "# only a comment\n"])
def test_empty_file(tmp_path: pathlib.Path, text: str) -> None:
    path = write(tmp_path, text)
    err = load_error(path)
    assert err.message == "the file is empty"
    assert err.line is None and err.column is None
    assert str(err) == f"{path}: the file is empty"


def test_missing_file(tmp_path: pathlib.Path) -> None:
    path = tmp_path / "nope.yaml"
    err = load_error(path)
    assert err.message == "cannot read the file: No such file or directory"
    assert err.path == str(path)
    assert err.line is None


def test_directory_path(tmp_path: pathlib.Path) -> None:
    err = load_error(tmp_path)
    assert err.message.startswith("cannot read the file: ")
    assert err.line is None


def test_not_utf8(tmp_path: pathlib.Path) -> None:
    path = tmp_path / "latin1.yaml"
    path.write_bytes(b"name: ok\nlabel: caf\xe9\n")
    err = load_error(path)
    assert (err.line, err.column) == (2, 11)
    assert err.message == "the file is not valid UTF-8 text (unexpected byte 0xe9)"


def test_control_character_refused(tmp_path: pathlib.Path) -> None:
    err = load_error(write(tmp_path, "a: 1\nb: 'x\x01'\n"))
    assert (err.line, err.column) == (2, 6)
    assert "not allowed in YAML (#x0001)" in err.message


def test_utf8_bom_accepted(tmp_path: pathlib.Path) -> None:
    path = tmp_path / "bom.yaml"
    path.write_bytes("\ufeffname: é\n".encode("utf-8"))
    data, source = load_yaml(path)
    assert data == {"name": "é"}
    assert source.position(("name",)) == (1, 1)


def test_deep_nesting_refused(tmp_path: pathlib.Path) -> None:
    err = load_error(write(tmp_path, "[" * 5000))
    assert "nested too deeply" in err.message


def test_libyaml_and_the_python_parser_agree_on_data_and_positions(tmp_path: pathlib.Path) -> None:
    """The fast path (libyaml) gives the data and source map the pure-Python parser gives, on every
    shipped mission and on flow and block styles, anchors and a byte-order mark."""
    import yaml

    from conftest import MISSIONS
    from eaauvs._yamlsource import _parse

    assert yaml.__with_libyaml__, "PyYAML was built without libyaml: large mission files load slowly"
    bom = tmp_path / "bom.yaml"
    bom.write_bytes("\ufeffname: é\nlist: [a, {b: c}]\n".encode())
    paths = [*sorted(MISSIONS.glob("*.yaml")), write(tmp_path, MISSION),
             write(tmp_path, "base: &b {kp: 1}\nother: *b\n", "alias.yaml"), bom]
    for path in paths:
        text = path.read_bytes().decode("utf-8-sig")
        assert _parse(str(path), text, yaml.CSafeLoader) == _parse(str(path), text, yaml.SafeLoader), path


def test_error_str_with_position() -> None:
    err = MissionSourceError("m.yaml", 3, 7, "boom")
    assert str(err) == "m.yaml:3:7: boom"
    assert (err.path, err.line, err.column, err.message) == ("m.yaml", 3, 7, "boom")


# ---------------------------------------------------------------- pydantic


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class PidParams(Strict):
    type: Literal["pid"]
    kp: float
    ki: float = 0.0
    mode: Literal["fast", "slow"] = "fast"


class LqrParams(Strict):
    type: Literal["lqr"]
    q: Annotated[float, Field(gt=0)]


class Agent(Strict):
    id: str
    rate: Annotated[int, Field(ge=1, le=100)] = 10
    enabled: bool = True
    controller: Annotated[Union[PidParams, LqrParams], Field(discriminator="type")]


class Mission(Strict):
    name: str
    agents: list[Agent]
    tag: Union[int, str] = 0


AGENTS = """\
name: demo
agents:
  - id: a1
    controller:
      type: pid
      kp: abc
  - id: a2
    rate: 500
    controller:
      type: lqr
      q: -1
"""


def errors_for(path: pathlib.Path, model: type[BaseModel], **kwargs: object) -> list[str]:
    data, source = load_yaml(path)
    with pytest.raises(pydantic.ValidationError) as info:
        model.model_validate(data)
    return format_validation_errors(str(path), info.value, source, **kwargs)  # type: ignore[arg-type]


def test_wrong_type_in_discriminated_union(tmp_path: pathlib.Path) -> None:
    path = write(tmp_path, AGENTS)
    assert errors_for(path, Mission) == [
        f"{path}:6:7: agents[0].controller.kp: expected a number, got 'abc'",
        f"{path}:8:5: agents[1].rate: must be at most 100, got 500",
        f"{path}:11:7: agents[1].controller.q: must be greater than 0.0, got -1",
    ]


def test_unknown_key(tmp_path: pathlib.Path) -> None:
    path = write(tmp_path, "name: x\nagents: []\ncolour: red\n")
    assert errors_for(path, Mission) == [f"{path}:3:1: colour: unknown field 'colour'"]


def test_unknown_key_with_allowed_names(tmp_path: pathlib.Path) -> None:
    text = "name: x\nagents:\n  - id: a\n    controller: {type: pid, kp: 1, kd: 2}\n"
    path = write(tmp_path, text)
    seen: list[tuple[object, ...]] = []

    def allowed(parent: tuple[object, ...]) -> list[str] | None:
        seen.append(parent)
        return ["type", "kp", "ki", "mode"] if parent[-1:] == ("controller",) else None

    assert errors_for(path, Mission, allowed=allowed) == [
        f"{path}:4:36: agents[0].controller.kd: unknown field 'kd'; "
        "expected one of: type, kp, ki, mode",
    ]
    assert seen == [("agents", 0, "controller")]


def test_missing_field_reported_at_parent(tmp_path: pathlib.Path) -> None:
    text = "name: x\nagents:\n  - id: a\n    controller:\n      type: pid\n      ki: 1\n"
    path = write(tmp_path, text)
    assert errors_for(path, Mission) == [
        f"{path}:4:5: agents[0].controller.kp: required field is missing",
    ]


def test_missing_top_level_field(tmp_path: pathlib.Path) -> None:
    path = write(tmp_path, "\n\nagents: []\n")
    assert errors_for(path, Mission) == [f"{path}:1:1: name: required field is missing"]


def test_literal_error(tmp_path: pathlib.Path) -> None:
    text = "name: x\nagents:\n  - id: a\n    controller: {type: pid, kp: 1, mode: turbo}\n"
    path = write(tmp_path, text)
    assert errors_for(path, Mission) == [
        f"{path}:4:36: agents[0].controller.mode: expected 'fast' or 'slow', got 'turbo'",
    ]


def test_union_tag_invalid_points_at_discriminator(tmp_path: pathlib.Path) -> None:
    text = "name: x\nagents:\n  - id: a\n    controller:\n      kp: 1\n      type: mpc\n"
    path = write(tmp_path, text)
    assert errors_for(path, Mission) == [
        f"{path}:6:7: agents[0].controller.type: expected one of 'pid', 'lqr', got 'mpc'",
    ]


def test_union_tag_missing(tmp_path: pathlib.Path) -> None:
    text = "name: x\nagents:\n  - id: a\n    controller:\n      kp: 1\n"
    path = write(tmp_path, text)
    assert errors_for(path, Mission) == [
        f"{path}:4:5: agents[0].controller: required field 'type' is missing",
    ]


def test_plain_union_member_names_stripped(tmp_path: pathlib.Path) -> None:
    path = write(tmp_path, "name: x\nagents: []\ntag: [1, 2]\n")
    assert errors_for(path, Mission) == [
        f"{path}:3:1: tag: expected an integer, got [1, 2]",
        f"{path}:3:1: tag: expected a text string, got [1, 2]",
    ]


def test_bool_and_string_and_list_types(tmp_path: pathlib.Path) -> None:
    text = "name: [1]\nagents:\n  - id: 5\n    enabled: maybe\n    controller: {type: pid, kp: 1}\n"
    path = write(tmp_path, text)
    assert errors_for(path, Mission) == [
        f"{path}:1:1: name: expected a text string, got [1]",
        f"{path}:3:5: agents[0].id: expected a text string, got 5",
        f"{path}:4:5: agents[0].enabled: expected true or false, got 'maybe'",
    ]
    path = write(tmp_path, "name: x\nagents: {a: 1}\n", "b.yaml")
    assert errors_for(path, Mission) == [f"{path}:2:1: agents: expected a list, got {{'a': 1}}"]


def test_long_input_is_truncated(tmp_path: pathlib.Path) -> None:
    path = write(tmp_path, f"name: x\nagents:\n  - id: a\n    rate: {'z' * 100}\n"
                           "    controller: {type: pid, kp: 1}\n")
    (line,) = errors_for(path, Mission)
    assert line == f"{path}:4:5: agents[0].rate: expected an integer, got '{'z' * 36}..."


def test_loc_prefix_for_sub_tree(tmp_path: pathlib.Path) -> None:
    text = AGENTS.replace("      q: -1\n", "      q: x\n      r: 1\n")
    path = write(tmp_path, text)
    data, source = load_yaml(path)
    with pytest.raises(pydantic.ValidationError) as info:
        LqrParams.model_validate(data["agents"][1]["controller"])
    lines = format_validation_errors(str(path), info.value, source,
                                     loc_prefix=("agents", 1, "controller"))
    assert lines == [
        f"{path}:11:7: agents[1].controller.q: expected a number, got 'x'",
        f"{path}:12:7: agents[1].controller.r: unknown field 'r'",
    ]


def test_unknown_field_not_in_source_map_still_named(tmp_path: pathlib.Path) -> None:
    path = write(tmp_path, AGENTS)
    _, source = load_yaml(path)
    with pytest.raises(pydantic.ValidationError) as info:
        LqrParams.model_validate({"type": "lqr", "q": 1, "zz": 1})
    lines = format_validation_errors(str(path), info.value, source,
                                     loc_prefix=("agents", 1, "controller"))
    assert lines == [f"{path}:9:5: agents[1].controller.zz: unknown field 'zz'"]


def test_validator_names_stripped_from_loc(tmp_path: pathlib.Path) -> None:
    def positive(value: int) -> int:
        if value <= 0:
            raise ValueError("must be positive")
        return value

    class Box(Strict):
        size: Union[Annotated[int, pydantic.AfterValidator(positive)], list[int]]

    path = write(tmp_path, "# box\nsize: -3\n")
    lines = errors_for(path, Box)
    assert lines == [
        f"{path}:2:1: size: must be positive, got -3",
        f"{path}:2:1: size: expected a list, got -3",
    ]


def test_union_tag_equal_to_a_key_is_stripped(tmp_path: pathlib.Path) -> None:
    text = "name: x\nagents:\n  - id: a\n    controller: {type: pid, pid: 1, kp: z}\n"
    path = write(tmp_path, text)
    assert errors_for(path, Mission) == [
        f"{path}:4:37: agents[0].controller.kp: expected a number, got 'z'",
        f"{path}:4:29: agents[0].controller.pid: unknown field 'pid'",
    ]


def test_enum_and_value_error_fallback(tmp_path: pathlib.Path) -> None:
    import enum

    class Colour(enum.Enum):
        RED = "red"
        BLUE = "blue"

    class Paint(Strict):
        colour: Colour
        size: int

        @pydantic.field_validator("size")
        @classmethod
        def even(cls, value: int) -> int:
            if value % 2:
                raise ValueError("size must be even")
            return value

    path = write(tmp_path, "colour: green\nsize: 3\n")
    assert errors_for(path, Paint) == [
        f"{path}:1:1: colour: expected 'red' or 'blue', got 'green'",
        f"{path}:2:1: size: size must be even, got 3",
    ]


def test_render_loc() -> None:
    assert render_loc(("agents", 2, "params", "kp")) == "agents[2].params.kp"
    assert render_loc((0, "a")) == "[0].a"
    assert render_loc(("a b", "c")) == "['a b'].c"
    assert render_loc(()) == ""


# ---------------------------------------------------------------- size


def big_mission(size: int) -> str:
    """A valid mission of about ``size`` bytes (at most): a waypoints task with as many points as fit."""
    head = """\
name: big
vehicle: {type: openrov, name: rov1}
clock: {mode: simulated, until: 60}
agents:
  - type: depth-from-pressure
  - type: heading-from-imu
plan:
  tasks:
    - name: survey
      behaviours:
        - type: waypoints
          params:
            speed: 1.0
            points:
"""
    lines = [head]
    total = len(head)
    for i in range(size):
        line = f"              - [{(i * 37) % 1000 / 10:.1f}, {(i * 53) % 1000 / 10:.1f}]\n"
        if total + len(line) > size:
            break
        lines.append(line)
        total += len(line)
    return "".join(lines)


def test_a_file_over_the_limit_is_refused_without_being_read(tmp_path: pathlib.Path) -> None:
    assert MAX_FILE_BYTES == 1024 * 1024
    sparse = tmp_path / "huge.yaml"
    with open(sparse, "wb") as f:
        f.truncate(8 * 1024 ** 3)  # 8 GiB of holes: reading it would take all the memory
    err = load_error(sparse)
    assert err.line is None
    assert str(err) == (f"{sparse}: the file is 8192 MiB (8589934592 bytes); a mission file may be at most "
                        "1 MiB (1048576 bytes)")
    just = write(tmp_path, "name: x\n" + "#" * (MAX_FILE_BYTES - len("name: x\n") - 1) + "\n", "just.yaml")
    assert just.stat().st_size == MAX_FILE_BYTES and load_yaml(just)[0] == {"name": "x"}
    just.write_text(just.read_text() + "\n")
    assert load_error(just).message == ("the file is 1 MiB (1048577 bytes); a mission file may be at most "
                                        "1 MiB (1048576 bytes)")


def test_a_pipe_is_read_no_further_than_the_limit(tmp_path: pathlib.Path) -> None:
    import os
    import threading

    fifo = tmp_path / "mission.fifo"
    os.mkfifo(fifo)
    written: list[int] = []

    def feed() -> None:
        with open(fifo, "wb") as f:
            try:
                for _ in range(64):
                    written.append(f.write(b"# " + b"x" * 65533 + b"\n"))
            except BrokenPipeError:  # the loader stopped reading
                pass

    writer = threading.Thread(target=feed)
    writer.start()
    try:
        err = load_error(fifo)
    finally:
        writer.join(10)
    assert err.message == "the file is more than 1048576 bytes; a mission file may be at most 1 MiB (1048576 bytes)"
    assert sum(written) < 64 * 65536


def test_the_cli_refuses_an_oversized_mission_with_a_sentence(tmp_path: pathlib.Path) -> None:
    from conftest import run_cli

    path = tmp_path / "big.yaml"
    path.write_text(big_mission(MAX_FILE_BYTES) + "# " + "x" * 1000 + "\n")
    size = path.stat().st_size
    for command in ("run", "validate"):
        proc = run_cli(command, str(path))
        assert proc.returncode == 2, proc.stderr
        assert "Traceback" not in proc.stderr
        assert proc.stderr.splitlines()[0] == (f"{path}: the file is 1 MiB ({size} bytes); a mission file may be "
                                               "at most 1 MiB (1048576 bytes)")


def test_a_1_mib_mission_loads_whole(tmp_path: pathlib.Path, registry) -> None:
    """A mission at the size limit loads, every point in it (what the load costs against PyYAML's pure-Python
    loader is ``bench/bench_mission_load.py``'s)."""
    from eaauvs._mission import load_mission

    path = tmp_path / "big.yaml"
    path.write_text(big_mission(MAX_FILE_BYTES))
    assert MAX_FILE_BYTES - 100 < path.stat().st_size <= MAX_FILE_BYTES
    mission = load_mission(path, registry)
    points = mission.plan.tasks[0].behaviours[0].params["points"]
    assert len(points) == path.read_text().count("- [")
