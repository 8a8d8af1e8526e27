"""Load mission YAML files safely and report errors with file positions.

Mission files are plain YAML written by people, so every problem with them
should be reported as ``file:line:column: message``.  This module provides:

* :func:`load_yaml` -- parses a file with PyYAML's *safe* loader only, refuses
  files larger than :data:`MAX_FILE_BYTES` (1 MiB) before reading them,
  duplicate keys, non-standard tags and merge keys (``<<``), and returns the
  data together with a :class:`SourceMap`;
* :class:`SourceMap` -- maps a location path such as
  ``("agents", 2, "params", "kp")`` to the 1-based ``(line, column)`` where it
  is written;
* :func:`format_validation_errors` -- turns a :class:`pydantic.ValidationError`
  into one readable line per error, positioned with the source map;
* :class:`MissionSourceError` -- the single exception raised for unusable files.

Anchors and aliases are allowed.  Paths reached through an alias are mapped to
the positions where the anchored value is written; expansion through aliases
is capped so that a "billion laughs" file is refused instead of hanging.

Parsing uses libyaml (PyYAML's C parser) where PyYAML was built with it, and
the pure-Python parser otherwise; a file libyaml refuses is read again with the
pure-Python parser, whose messages (and positions) the errors quote. Python's
cyclic garbage collector is paused while a file is parsed: the node tree holds
no cycles, and the collector's passes over the growing tree made composing a
1 MiB file take 3.5 times as long.
"""

from __future__ import annotations

import contextlib
import gc
import os
import pathlib
import re
import stat
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Union

import pydantic
import yaml

from ._errors import MissionSourceError

Loc = tuple[Union[str, int], ...]
"""A location path: mapping keys and list indices from the top-level value."""

_YAML_TAG = "tag:yaml.org,2002:"
_ALLOWED_TAGS = frozenset(
    _YAML_TAG + name
    for name in ("null", "bool", "int", "float", "str", "binary", "timestamp",
                 "seq", "map", "omap", "pairs", "set")
)
_MERGE_TAG = _YAML_TAG + "merge"
_VALUE_TAG = _YAML_TAG + "value"
_MAX_ALIAS_EXPANSION = 100_000
MAX_FILE_BYTES = 1024 * 1024
"""The largest mission file :func:`load_yaml` reads, in bytes (1 MiB)."""
_FAST_LOADER: type[Any] | None = getattr(yaml, "CSafeLoader", None)  # libyaml's parser, the safe constructor
_MAX_REPR = 40


@dataclass(frozen=True, eq=False)
class SourceMap:
    """Maps location paths to 1-based ``(line, column)`` positions in a file.

    For a mapping entry the position is where its *key* starts; for a list
    item it is where the item starts.  The root ``()`` is always ``(1, 1)``.
    """

    positions: Mapping[Loc, tuple[int, int]] = field(default_factory=dict)

    def __contains__(self, loc: object) -> bool:
        return loc == () or loc in self.positions

    def position(self, loc: Loc) -> tuple[int, int]:
        """Return the position of ``loc``, or of its longest known prefix."""
        loc = tuple(loc)
        for end in range(len(loc), 0, -1):
            found = self.positions.get(loc[:end])
            if found is not None:
                return found
        return (1, 1)


def _tag_name(tag: str) -> str:
    """Render a resolved tag the way a user writes it (``!!python/...``)."""
    return "!!" + tag[len(_YAML_TAG):] if tag.startswith(_YAML_TAG) else tag


def _mark_pos(mark: Any) -> tuple[int | None, int | None]:
    if mark is None:
        return None, None
    return mark.line + 1, mark.column + 1


class _Walker:
    """Checks a composed node tree and records the position of every path."""

    def __init__(self, path: str, loader: yaml.SafeLoader) -> None:
        self.path = path
        self.loader = loader
        self.positions: dict[Loc, tuple[int, int]] = {}
        self.seen: set[yaml.Node] = set()  # nodes hash by identity
        self.ancestors: set[yaml.Node] = set()
        self.expansion = 0

    def error(self, node: yaml.Node, message: str) -> MissionSourceError:
        line, column = _mark_pos(node.start_mark)
        return MissionSourceError(self.path, line, column, message)

    def construct_scalar(self, node: yaml.Node) -> Any:
        """Construct a scalar now, so conversion errors get a position."""
        try:
            return self.loader.construct_object(node, deep=True)
        except yaml.YAMLError:
            raise
        except (ValueError, TypeError, AttributeError, OverflowError) as exc:
            raise self.error(node, f"the value {node.value!r} cannot be read as "
                                   f"{_tag_name(node.tag)}: {exc}") from None

    def walk(self, node: yaml.Node, loc: Loc) -> None:
        """Check ``node`` (tags, keys, aliases) and record positions below ``loc``."""
        if node in self.seen:  # reached again, through an alias
            if node in self.ancestors:
                raise self.error(node, "an alias refers to a value that contains it")
            self.expansion += 1
            if self.expansion > _MAX_ALIAS_EXPANSION:
                raise self.error(node, "aliases expand to too many values")
        else:
            self.seen.add(node)
        if node.tag not in _ALLOWED_TAGS:
            if node.tag in (_VALUE_TAG, _MERGE_TAG):
                raise self.error(node, f"the value {node.value!r} must be quoted")
            raise self.error(node, f"the tag '{_tag_name(node.tag)}' is not allowed; "
                                   "mission files use plain YAML")
        if isinstance(node, yaml.ScalarNode):
            self.construct_scalar(node)
            return
        self.ancestors.add(node)
        try:
            self.walk_children(node, loc)
        finally:
            self.ancestors.discard(node)

    def walk_children(self, node: yaml.Node, loc: Loc) -> None:
        """Walk the items of a sequence or the entries of a mapping."""
        if isinstance(node, yaml.SequenceNode):
            for index, item in enumerate(node.value):
                self.positions.setdefault(loc + (index,), _pos(item))
                self.walk(item, loc + (index,))
        elif isinstance(node, yaml.MappingNode):
            first_line: dict[Any, int] = {}
            for key_node, value_node in node.value:
                if key_node.tag == _MERGE_TAG:
                    raise self.error(key_node, "merge keys ('<<') are not supported; "
                                               "write the keys out in full")
                if not isinstance(key_node, yaml.ScalarNode):
                    raise self.error(key_node, "a mapping key must be a plain value, "
                                               "not a list or mapping")
                self.walk(key_node, loc)
                key = self.construct_scalar(key_node)
                line = key_node.start_mark.line + 1
                if key in first_line:
                    raise self.error(key_node, f"duplicate key {key!r} "
                                               f"(first defined on line {first_line[key]})")
                first_line[key] = line
                self.positions.setdefault(loc + (key,), _pos(key_node))
                self.walk(value_node, loc + (key,))


def _pos(node: yaml.Node) -> tuple[int, int]:
    return node.start_mark.line + 1, node.start_mark.column + 1


def _size_text(n: int) -> str:
    """``1 MiB``, ``5.2 MiB``, ``300 KiB``."""
    if n >= 1024 * 1024:
        return f"{n / (1024 * 1024):.1f}".removesuffix(".0") + " MiB"
    return f"{n / 1024:.0f} KiB"


def _read_bytes(path: pathlib.Path, max_bytes: int) -> bytes:
    """The file's bytes; a file larger than ``max_bytes`` is refused without reading it."""
    name = str(path)

    def too_large(size: int | None) -> MissionSourceError:
        what = f"{_size_text(size)} ({size} bytes)" if size is not None else f"more than {max_bytes} bytes"
        return MissionSourceError(name, None, None, f"the file is {what}; a mission file may be at most "
                                                    f"{_size_text(max_bytes)} ({max_bytes} bytes)")

    try:
        with open(path, "rb") as f:
            info = os.fstat(f.fileno())
            if stat.S_ISREG(info.st_mode) and info.st_size > max_bytes:
                raise too_large(info.st_size)
            raw = f.read(max_bytes + 1)  # a pipe, or a file that grew: no more than one byte beyond the limit
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise MissionSourceError(name, None, None, f"cannot read the file: {reason}") from None
    if len(raw) > max_bytes:
        raise too_large(None)
    return raw


def _read_text(path: pathlib.Path, max_bytes: int) -> str:
    raw = _read_bytes(path, max_bytes)
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        line_start = raw.rfind(b"\n", 0, exc.start) + 1
        column = len(raw[line_start:exc.start].decode("utf-8", "replace")) + 1
        raise MissionSourceError(
            str(path), line, column,
            f"the file is not valid UTF-8 text (unexpected byte 0x{raw[exc.start]:02x})",
        ) from None


def _reader_error(name: str, text: str, exc: yaml.reader.ReaderError) -> MissionSourceError:
    """Convert a reader error (a forbidden control character) to a positioned error."""
    line = text.count("\n", 0, exc.position) + 1
    column = exc.position - (text.rfind("\n", 0, exc.position) + 1) + 1
    return MissionSourceError(name, line, column,
                              "the file contains a character that is not allowed "
                              f"in YAML (#x{exc.character:04x})")


@contextlib.contextmanager
def _collector_paused() -> Iterator[None]:
    """Pause Python's cyclic garbage collector (reference counting still frees everything)."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def _parse(name: str, text: str, loader_class: type[Any]) -> tuple[Any, dict[Loc, tuple[int, int]]]:
    """Compose, check and construct the single document of ``text`` with ``loader_class``."""
    loader = loader_class(text)
    try:
        node = loader.get_single_node()
        if node is None:
            raise MissionSourceError(name, None, None, "the file is empty")
        walker = _Walker(name, loader)
        walker.walk(node, ())
        return loader.construct_document(node), walker.positions
    finally:
        loader.dispose()


def load_yaml(path: pathlib.Path, max_bytes: int = MAX_FILE_BYTES) -> tuple[Any, SourceMap]:
    """Parse a mission file safely; return its top-level value and source map.

    Raises :class:`MissionSourceError` for unreadable, empty or invalid files,
    files larger than ``max_bytes``, duplicate keys, merge keys and any tag
    beyond the standard YAML ones.
    """
    name = str(path)
    text = _read_text(path, max_bytes)
    with _collector_paused():
        if _FAST_LOADER is not None:
            try:
                data, positions = _parse(name, text, _FAST_LOADER)
            except yaml.YAMLError:
                pass  # read again below, for the pure-Python parser's message and position
            except RecursionError:
                raise MissionSourceError(name, None, None, "the file is nested too deeply") from None
            else:
                return data, SourceMap(MappingProxyType(positions))
        return _load_slowly(name, text)


def _load_slowly(name: str, text: str) -> tuple[Any, SourceMap]:
    """Parse with the pure-Python parser, turning every YAML error into a :class:`MissionSourceError`."""
    try:
        data, positions = _parse(name, text, yaml.SafeLoader)
    except yaml.MarkedYAMLError as exc:
        line, column = _mark_pos(exc.problem_mark or exc.context_mark)
        message = exc.problem or str(exc)
        if exc.context == "expected a single document in the stream":
            raise MissionSourceError(name, line, column,
                                     "the file holds more than one YAML document "
                                     "('---'); a mission file must be a single document"
                                     ) from None
        if exc.context and exc.context_mark is not None:
            message += f" ({exc.context}, which starts on line {exc.context_mark.line + 1})"
        elif exc.context:
            message += f" ({exc.context})"
        kind = ("invalid value" if isinstance(exc, yaml.constructor.ConstructorError)
                else "YAML syntax error")
        raise MissionSourceError(name, line, column, f"{kind}: {message}") from None
    except yaml.reader.ReaderError as exc:
        raise _reader_error(name, text, exc) from None
    except yaml.YAMLError as exc:
        raise MissionSourceError(name, None, None, f"YAML error: {exc}") from None
    except RecursionError:
        raise MissionSourceError(name, None, None, "the file is nested too deeply") from None
    return data, SourceMap(MappingProxyType(positions))


# ---------------------------------------------------------------------------
# Pydantic errors


def render_loc(loc: Loc) -> str:
    """Render a path as ``agents[2].params.kp``; odd keys use ``['a key']``."""
    out = ""
    for item in loc:
        if isinstance(item, str) and item and re.fullmatch(r"[^.\[\]\s'\"]+", item):
            out += f".{item}" if out else item
        else:
            out += f"[{item!r}]"
    return out


def _short(value: Any) -> str:
    """A short, YAML-flavoured repr of an input value."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    text = repr(value)
    return text if len(text) <= _MAX_REPR else text[: _MAX_REPR - 3] + "..."


_KEEP_LAST = frozenset({"missing", "extra_forbidden"})


def _clean_loc(loc: Loc, error_type: str, source: SourceMap) -> Loc:
    """Drop loc items that pydantic inserted and that are not keys in the data.

    Pydantic adds union member tags (``'pid'``, ``'int'``), validator names
    (``'function-after[...]'``) and ``'[key]'`` to locs.  A string item is kept
    if it leads to a path present in the source map, or if it is the last item
    of a ``missing`` or ``extra_forbidden`` error (those always name a field).  A known item is
    still dropped when the next item is known *without* it but not *with* it
    (a union tag that happens to equal a key).  Integer items are always kept.
    """
    out: Loc = ()
    for i, item in enumerate(loc):
        cand = out + (item,)
        nxt = loc[i + 1] if i + 1 < len(loc) else None
        if cand in source:
            if nxt is not None and out + (nxt,) in source and cand + (nxt,) not in source:
                continue
            out = cand
        elif isinstance(item, int) or (nxt is None and error_type in _KEEP_LAST):
            out = cand
    return out


_TYPE_WORDS = {
    "float_parsing": "a number", "float_type": "a number",
    "int_parsing": "an integer", "int_type": "an integer", "int_from_float": "an integer",
    "bool_parsing": "true or false", "bool_type": "true or false",
    "string_type": "a text string", "list_type": "a list", "tuple_type": "a list",
    "set_type": "a list", "dict_type": "a mapping", "model_type": "a mapping",
    "model_attributes_type": "a mapping", "none_required": "null",
}
_BOUNDS = {
    "greater_than": ("gt", "greater than"), "greater_than_equal": ("ge", "at least"),
    "less_than": ("lt", "less than"), "less_than_equal": ("le", "at most"),
    "multiple_of": ("multiple_of", "a multiple of"),
}
_NO_GOT = frozenset({"missing", "extra_forbidden", "union_tag_invalid", "union_tag_not_found"})


def _describe(err: Mapping[str, Any], loc: Loc,
              allowed: Callable[[Loc], list[str] | None] | None) -> str:
    kind: str = err["type"]
    ctx: Mapping[str, Any] = err.get("ctx") or {}
    if kind == "missing":
        return "required field is missing"
    if kind == "extra_forbidden":
        names = allowed(loc[:-1]) if allowed is not None and loc else None
        text = f"unknown field {str(loc[-1])!r}" if loc else "unknown field"
        return f"{text}; expected one of: {', '.join(names)}" if names else text
    if kind == "union_tag_invalid":
        return f"expected one of {ctx.get('expected_tags')}, got {_short(ctx.get('tag'))}"
    if kind == "union_tag_not_found":
        return f"required field {ctx.get('discriminator', '')} is missing"
    if kind in _TYPE_WORDS:
        text = f"expected {_TYPE_WORDS[kind]}"
    elif kind in ("literal_error", "enum"):
        text = f"expected {ctx.get('expected')}"
    elif kind in _BOUNDS:
        key, words = _BOUNDS[kind]
        text = f"must be {words} {ctx.get(key)}"
    elif kind in ("too_short", "string_too_short"):
        unit = "characters" if kind == "string_too_short" else "items"
        text = f"must have at least {ctx.get('min_length')} {unit}"
    elif kind in ("too_long", "string_too_long"):
        unit = "characters" if kind == "string_too_long" else "items"
        text = f"must have at most {ctx.get('max_length')} {unit}"
    elif kind == "finite_number":
        text = "must be a finite number"
    elif kind == "string_pattern_mismatch":
        text = f"must match the pattern {ctx.get('pattern')!r}"
    else:
        text = str(err.get("msg", "invalid value"))
        for prefix in ("Value error, ", "Assertion failed, "):
            text = text.removeprefix(prefix)
    value = err.get("input")
    if kind in _NO_GOT or (isinstance(value, dict) and kind not in _TYPE_WORDS):
        return text
    return f"{text}, got {_short(value)}"


def format_validation_errors(
    path: str,
    exc: pydantic.ValidationError,
    source: SourceMap,
    loc_prefix: Loc = (),
    allowed: Callable[[Loc], list[str] | None] | None = None,
) -> list[str]:
    """Return one ``path:line:col: field: message`` line per pydantic error.

    ``loc_prefix`` is prepended to every error's loc (for a sub-tree validated
    on its own).  ``allowed(parent_loc)`` may return the permitted field names
    of the mapping at ``parent_loc``, used for unknown-field messages.
    """
    lines: list[str] = []
    for err in exc.errors(include_url=False):
        kind = err["type"]
        loc = _clean_loc(tuple(loc_prefix) + tuple(err["loc"]), kind, source)
        if kind == "union_tag_invalid":
            disc = str(err.get("ctx", {}).get("discriminator", "")).strip("'\"")
            if loc + (disc,) in source:
                loc = loc + (disc,)
        line, column = source.position(loc)
        message = _describe(err, loc, allowed)
        where = f"{render_loc(loc)}: " if loc else ""
        lines.append(f"{path}:{line}:{column}: {where}{message}")
    return lines
