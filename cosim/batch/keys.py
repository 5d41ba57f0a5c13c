"""Dotted keys: how a batch file names a scenario key, and how a value is set there.

Dotted keys are scenario keys joined by ``.``, with ``[i]`` (from 0) indexing into lists:
``controller.alpha``, ``disturbance.xi0[1]``, ``controller.Q[3][3]``. Under
``plant.parameters`` and ``plant.map`` the rest of the key is one FMU variable name
(``plant.parameters.A[2,1]``); a name containing a dot is written in double quotes
(``plant.parameters."body.mass"``). A key the base leaves to a default (``controller.Q``) is
filled from the default first, so its entries can be swept.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from typing import Any

from cosim.spelling import closest_hint
from cosim.yaml_files import copy_tree

__all__ = ["KeyPath", "KeyPathError", "format_key", "get_path", "kind_of", "parse_key", "scenario_key_problem", "set_path"]

#: Mappings keyed by FMU variable names, whose keys may contain brackets and commas.
LITERAL_PARENTS = {("plant", "parameters"), ("plant", "map")}

KeyPath = list[str | int]

_NAME = re.compile(r'"([^"]+)"|([^.\[\]"]+)')

_INDEX = re.compile(r"\[(\d+)\]")


def parse_key(key: str) -> KeyPath:
    """Split a dotted key into names and list indices.

    ``controller.Q[3][3]`` gives ``['controller', 'Q', 3, 3]``; under ``plant.parameters`` and
    ``plant.map`` the rest is one name (``plant.parameters.A[2,1]`` gives
    ``['plant', 'parameters', 'A[2,1]']``); ``"..."`` quotes a name containing dots.

    Raises
    ------
    ValueError
        If the key is empty or malformed, with what was expected.
    """
    parts: KeyPath = []
    position = 0
    while True:
        if tuple(parts) in LITERAL_PARENTS and position < len(key) and key[position] != '"':
            parts.append(key[position:])
            return parts
        match = _NAME.match(key, position)
        if not match:
            raise ValueError(
                f"not a dotted key: expected names separated by '.', each optionally followed by [index], "
                f"e.g. controller.Q[3][3], at character {position + 1} of {key!r}"
            )
        parts.append(match.group(1) if match.group(1) is not None else match.group(2))
        position = match.end()
        while (index := _INDEX.match(key, position)) is not None:
            parts.append(int(index.group(1)))
            position = index.end()
        if position == len(key):
            return parts
        if key[position] != ".":
            raise ValueError(f"not a dotted key: expected '.' or [index] after {format_key(parts)!r} in {key!r}")
        position += 1


def format_key(path: Sequence[str | int]) -> str:
    """The dotted form of a parsed key (inverse of :func:`parse_key`)."""
    text = ""
    for part in path:
        if isinstance(part, int):
            text += f"[{part}]"
        else:
            name = f'"{part}"' if "." in part else part
            text += ("." if text else "") + name
    return text


def scenario_key_problem(path: KeyPath) -> str | None:
    """Whether a parsed key names a scenario key, judged against the scenario schema."""
    from cosim.scenario.schema import SCHEMA

    schema: Mapping[str, Any] = SCHEMA
    for depth, part in enumerate(path):
        if not isinstance(schema, Mapping) or "anyOf" in schema or "oneOf" in schema:
            return None  # the schema branches here; per-run validation judges the value
        kinds = schema.get("type")
        kinds = [kinds] if isinstance(kinds, str) else list(kinds or [])
        here = format_key(path[:depth]) or "(top level)"
        if isinstance(part, int):
            if kinds and "array" not in kinds:
                return f"{here} is not a list (expected {' or '.join(kinds)}), so [{part}] cannot index it"
            schema = schema.get("items", {})
            continue
        if kinds and "object" not in kinds:
            return f"{here} is not a mapping (expected {' or '.join(kinds)}), so it has no key {part!r}"
        properties = schema.get("properties", {})
        if part in properties:
            schema = properties[part]
        elif schema.get("additionalProperties") is False:
            known = list(properties)
            prefix = format_key(path[:depth])
            # The whole dotted key of each suggestion, as the batch file would write it.
            suggestion = closest_hint(format_key([*path[:depth], part]), [format_key([*path[:depth], k]) for k in known])
            return f"unknown scenario key {part!r}{' under ' + prefix if prefix else ''}{suggestion}; expected one of {', '.join(known)}"
        else:
            return None  # a free-form mapping (FMU parameters, a spectrum)
    return None


class KeyPathError(Exception):
    """A dotted key that cannot be applied to a scenario (message names the key)."""


def set_path(data: dict[str, Any], defaults: Any, path: KeyPath, value: Any, key: str) -> None:
    """Set ``data`` at ``path``, filling missing intermediate keys from ``defaults`` or {}."""
    node: Any = data
    default: Any = defaults
    for depth, part in enumerate(path):
        last = depth == len(path) - 1
        where = format_key(path[:depth]) or "the scenario"
        if isinstance(part, int):
            if not isinstance(node, list):
                raise KeyPathError(f"{key}: {where} is {kind_of(node)}, not a list, so [{part}] cannot index it")
            if part >= len(node):
                raise KeyPathError(f"{key}: index [{part}] out of range: {where} has {len(node)} entr{'y' if len(node) == 1 else 'ies'}")
        else:
            if not isinstance(node, dict):
                raise KeyPathError(f"{key}: {where} is {kind_of(node)}, not a mapping, so it has no key {part!r}")
        if last:
            node[part] = copy_tree(value)
            return
        child_default = _child(default, part)
        if isinstance(part, str) and node.get(part) is None:
            if isinstance(child_default, (dict, list)):
                node[part] = copy_tree(child_default)
            elif isinstance(path[depth + 1], str):
                node[part] = {}
            else:
                raise KeyPathError(f"{key}: the base scenario has no list at {format_key(path[: depth + 1])} to index")
        node, default = node[part], child_default


def _child(node: Any, part: str | int) -> Any:
    if isinstance(part, int):
        return node[part] if isinstance(node, list) and part < len(node) else None
    return node.get(part) if isinstance(node, dict) else None


def get_path(data: Any, path: KeyPath) -> Any:
    for part in path:
        data = _child(data, part)
        if data is None:
            return None
    return data


def kind_of(value: Any) -> str:
    names = {dict: "a mapping", list: "a list", str: "a string", bool: "true/false", type(None): "null"}
    return names.get(type(value), "a number")
