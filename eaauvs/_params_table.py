"""A plug-in's parameters as a table, for ``eaauvs agents NAME``: each field's name, type, default, unit and
description, with the fields of nested models as dotted names (``max_depth.limit_m``).

The table is read off the parameters' JSON Schema, the one a mission file is checked against, so the types
are those a YAML file gives (number, boolean, a list, a mapping). Units come from where the code keeps them:
the start of a field's description (``"m; warn beyond it"``), a description's closing ``", kg m^2"``, or the
field's name (``max_age_s``).
"""

from __future__ import annotations

import json
import re
import textwrap
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel

__all__ = ["Row", "parameter_rows", "format_table", "split_unit"]

# the unit words a description may start with, and that a unit made of them may combine with / ^ ( ) and 'per'
_ATOMS = frozenset({"m", "s", "kg", "N", "rad", "deg", "Hz", "rpm", "px", "Pa", "bar", "psu", "ms",
                    "mm", "fraction", "widths", "DN"})
_SUFFIXES = (("_m_s", "m/s"), ("_rad_s", "rad/s"), ("_deg_s", "deg/s"), ("_m", "m"), ("_s", "s"), ("_deg", "deg"),
             ("_rad", "rad"), ("_hz", "Hz"), ("_rpm", "rpm"), ("_kg", "kg"))
_WORD = re.compile(r"[^\s,;:]+")
_CLAUSE_END = re.compile(r"\s*[,;:]\s*|\s+(?=\()|$")
_CELL_MAX = 48  # a longer type or default is cut short ('...'): the JSON Schema (--json) has it whole


@dataclass(frozen=True)
class Row:
    name: str
    type: str
    default: str
    unit: str
    description: str


def _unit_word(word: str, after_per: bool = False) -> bool:
    """``m``, ``m/s^2``, ``kg`` ``m^2/(s`` ``rad)``: a word of a unit (one opening with '(' only after 'per')."""
    if not word or (word.startswith("(") and not after_per):
        return False
    parts = word.replace("(", "").replace(")", "").split("/")
    for i, part in enumerate(parts):
        base, _, power = part.partition("^")
        if power and not re.fullmatch(r"-?\d+", power):
            return False
        if base not in _ATOMS and not (base == "1" and i == 0 and len(parts) > 1):
            return False
    return True


def _unit_at(text: str) -> int:
    """The length of the unit ``text`` starts with: words of units one space apart, 'per' between them."""
    end = pos = 0
    after_per = False
    while (match := _WORD.match(text, pos)) is not None:
        word = match.group()
        if word == "per" and end and not after_per:
            after_per = True
        elif _unit_word(word, after_per):
            end, after_per = match.end(), False
        else:
            break
        if text[match.end():match.end() + 1] != " ":
            break
        pos = match.end() + 1
    return end


def split_unit(description: str) -> tuple[str, str]:
    """(unit, the rest): ``"m; warn beyond it"`` is ("m", "warn beyond it"); ``"N s/m, N m s/rad (assumed)"``
    ("N s/m, N m s/rad", "(assumed)"). A unit that begins a sentence (``"m below the surface"``) is named and
    the description kept whole; one that closes it (``"Ixx Iyy Izz about the CG, kg m^2 (assumed)"``) too."""
    units: list[str] = []
    pos = 0
    while True:
        n = _unit_at(description[pos:])
        if not n:
            break
        units.append(description[pos:pos + n])
        pos += n
        sep = _CLAUSE_END.match(description, pos)
        if sep is None:  # the unit runs on into the sentence: name it, keep the words
            return ", ".join(units), description
        if description[pos:sep.end()].strip() == "," and _unit_at(description[sep.end():]):
            pos = sep.end()  # "N s/m, N m s/rad": a unit per part of a vector
            continue
        return ", ".join(units), description[sep.end():]
    if units:
        return ", ".join(units), description
    closing = re.search(r",\s+([^,;:]+?)(?:\s+\([^)]*\))?$", description)
    if closing and _unit_at(closing.group(1)) == len(closing.group(1)):
        return closing.group(1), description
    return "", description


def _suffix_unit(name: str) -> str:
    return next((unit for suffix, unit in _SUFFIXES if name.endswith(suffix)), "")


def _number(value: Any) -> str:
    """``2``, not ``2.0``; every digit of ``0.015``."""
    text = repr(value)
    return text[:-2] if isinstance(value, float) and text.endswith(".0") else text


def _flow(value: Any) -> str:
    """A value as YAML's flow style writes it: ``null``, ``true``, ``[0, 0, 0]``, ``{response: hold}``."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return _number(value)
    if isinstance(value, str):
        return value if value and re.fullmatch(r"[\w./@+-][\w ./@+-]*", value) else json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_flow(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {_flow(v)}" for k, v in value.items()) + "}"
    return str(value)


class _Schema:
    def __init__(self, schema: dict[str, Any]) -> None:
        self.defs = schema.get("$defs", {})

    def resolve(self, node: dict[str, Any]) -> dict[str, Any]:
        ref = node.get("$ref")
        return self.defs.get(ref.rsplit("/", 1)[-1], {}) if isinstance(ref, str) else node

    def model(self, node: dict[str, Any]) -> dict[str, Any] | None:
        """The object with named fields ``node`` is, or holds beside null and shorthands."""
        for part in [node, *node.get("anyOf", ())]:
            part = self.resolve(part)
            if isinstance(part.get("properties"), dict):
                return part
        return None

    def type_text(self, node: dict[str, Any]) -> str:
        node = self.resolve(node)
        if "anyOf" in node:
            parts = [self.type_text(p) for p in node["anyOf"]]
            parts = [p for p in parts if p != "null"] + ["null"] * ("null" in parts)
            return " | ".join(dict.fromkeys(parts))
        if "const" in node:
            return _flow(node["const"])
        if "enum" in node:
            return " | ".join(_flow(v) for v in node["enum"])
        kind = node.get("type")
        if isinstance(kind, list):
            return " | ".join(kind)
        if kind in ("number", "integer"):
            return kind + _bounds(node)
        if kind == "array":
            if "prefixItems" in node:
                items = [self.type_text(p) for p in node["prefixItems"]]
                if len(items) > 3 and len(set(items)) == 1:
                    return f"[{items[0]} x {len(items)}]"
                return "[" + ", ".join(items) + "]"
            items = node.get("items")
            if not items:
                return "list"
            inner = self.type_text(items)
            return "list of mappings" if inner == "mapping" else f"list of {inner}"
        if kind == "object":
            values = node.get("additionalProperties")
            if isinstance(node.get("properties"), dict) or not isinstance(values, dict) or not values:
                return "mapping"
            inner = self.type_text(values)
            return "mapping" if inner == "mapping" else f"mapping to {inner}"
        if kind == "string":
            return "path" if node.get("format") == "path" else "string"
        return kind or "any"


def _bounds(node: dict[str, Any]) -> str:
    lo, hi = node.get("exclusiveMinimum", node.get("minimum")), node.get("exclusiveMaximum", node.get("maximum"))
    if lo is not None and hi is not None:
        return (f" in {'(' if 'exclusiveMinimum' in node else '['}{_number(lo)}, "
                f"{_number(hi)}{')' if 'exclusiveMaximum' in node else ']'}")
    if lo is not None:
        return f" {'>' if 'exclusiveMinimum' in node else '>='} {_number(lo)}"
    if hi is not None:
        return f" {'<' if 'exclusiveMaximum' in node else '<='} {_number(hi)}"
    return ""


def parameter_rows(model: type[BaseModel]) -> list[Row]:
    """One row per field, the fields of a nested model after it with dotted names (``list[].field`` for a
    list of models, ``mapping.<name>.field`` for a mapping of them)."""
    schema = model.model_json_schema()
    s = _Schema(schema)
    rows: list[Row] = []

    def walk(obj: dict[str, Any], prefix: str, seen: tuple[str, ...]) -> None:
        required = set(obj.get("required", ()))
        for name, node in obj.get("properties", {}).items():
            unit, description = split_unit(" ".join(str(node.get("description", "")).split()))
            default = _flow(node["default"]) if "default" in node else ("required" if name in required else "")
            inner, path = s.model(node), prefix + name
            if inner is None:
                resolved = s.resolve(node)
                if resolved.get("type") == "array" and isinstance(resolved.get("items"), dict):
                    inner, path = s.model(resolved["items"]), path + "[]"
                elif resolved.get("type") == "object" and isinstance(resolved.get("additionalProperties"), dict):
                    inner, path = s.model(resolved["additionalProperties"]), path + ".<name>"
            title = inner.get("title", "") if inner is not None else ""
            expand = inner is not None and title not in seen  # a model that holds itself is shown once
            if expand and isinstance(node.get("default"), dict) and all(
                    _flow(v) == _flow(inner["properties"].get(k, {}).get("default", object()))
                    for k, v in node["default"].items()):
                default = ""  # the defaults of its fields, in their rows
            if not description and inner is not None:  # the model's own docstring, its first sentence
                description = " ".join(str(inner.get("description", "")).split()).split(". ")[0].rstrip(".")
            rows.append(Row(prefix + name, s.type_text(node), default, unit or _suffix_unit(name), description))
            if expand:
                walk(inner, path + ".", seen + (title,))

    walk(schema, "", (schema.get("title", ""),))
    return rows


def format_table(rows: list[Row], width: int | None = None) -> str:
    """Aligned columns; with a ``width`` (a terminal's), descriptions wrap under their column."""
    head = Row("parameter", "type", "default", "unit", "description")
    table = [(r.name, _cut(r.type), _cut(r.default), r.unit, r.description) for r in (head, *rows)]
    cols = [max(len(cells[i]) for cells in table) for i in range(4)]
    indent = sum(cols) + 2 * len(cols)
    lines = []
    for *cells, description in table:
        line = "".join(cell.ljust(w) + "  " for cell, w in zip(cells, cols))
        if width is not None and width - indent >= 30 and description:
            wrapped = textwrap.wrap(description, width - indent)
            lines.append(line + wrapped[0])
            lines += [" " * indent + more for more in wrapped[1:]]
        else:
            lines.append((line + description).rstrip())
    return "\n".join(lines)


def _cut(cell: str) -> str:
    return cell if len(cell) <= _CELL_MAX else cell[:_CELL_MAX - 3] + "..."
