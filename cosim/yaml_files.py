"""Reading YAML files: one reader for scenarios, batches and coefficient files.

The reader follows the YAML 1.2 core schema, not PyYAML's YAML 1.1 default, so that values read
as people write them (``docs/scenarios.md``, general rules):

- numbers: ``1e-3``, ``1E5``, ``2.5``, ``-7``, ``0x1F``, ``0o17``, ``.inf``, ``.nan``; integers
  must fit in 64 bits and floats in the float range (``1e999`` is refused, not read as infinity);
- ``true``/``false`` are the only booleans and ``null``/``~`` (or nothing) the only null:
  YAML 1.1's ``yes``, ``no``, ``on``, ``off`` are text;
- ``1:30`` (YAML 1.1 sexagesimal), ``010`` (1.1 octal: here decimal 10), ``1_000`` and dates
  are not special: dates and the others are text, so a key that needs a number refuses them;
- no merge keys: ``<<`` is an ordinary key.

A document is also refused when it is hostile or ambiguous, before any value is built: a key
given twice in one mapping, a key that is not text, aliases that expand it beyond
:data:`MAX_EXPANDED_NODES` (a "billion laughs" document), a recursive alias, a file over
:data:`MAX_FILE_BYTES` or nested deeper than :data:`MAX_DEPTH`. Aliases that pass are expanded
into independent copies, so that setting a value in one place never changes another.

Every problem is an :class:`~cosim.errors.InputError` naming the file, the line and the column,
never a parser traceback; a character YAML does not allow in a file (a NUL byte, most control
characters) too.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any, ClassVar

import yaml
from yaml.constructor import ConstructorError
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from cosim.errors import InputError

__all__ = ["MAX_DEPTH", "MAX_EXPANDED_NODES", "MAX_FILE_BYTES", "copy_tree", "read_yaml"]

#: Largest file read; scenario, batch and coefficient files are a few kilobytes.
MAX_FILE_BYTES = 10 * 1024 * 1024
#: Most values (nodes) a document may expand to through its aliases.
MAX_EXPANDED_NODES = 100_000
#: Deepest nesting of mappings and lists (a scenario needs five levels).
MAX_DEPTH = 64

_STR = "tag:yaml.org,2002:str"
_INT64 = 2**63

# The YAML 1.2 core schema's tag resolution (YAML 1.2.2, section 10.3.2).
_CORE_RESOLVERS = (
    ("tag:yaml.org,2002:null", r"^(?:~|null|Null|NULL|)$", ["~", "n", "N", ""]),
    ("tag:yaml.org,2002:bool", r"^(?:true|True|TRUE|false|False|FALSE)$", list("tTfF")),
    ("tag:yaml.org,2002:int", r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$", list("-+0123456789")),
    (
        "tag:yaml.org,2002:float",
        r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$",
        list("-+0123456789."),
    ),
)


class _CoreLoader(yaml.SafeLoader):
    """PyYAML's safe loader with the YAML 1.2 core schema's scalars instead of YAML 1.1's."""

    # An empty table of its own: add_implicit_resolver would otherwise start from a copy of
    # SafeLoader's YAML 1.1 resolvers (yes/no booleans, sexagesimal numbers, dates).
    yaml_implicit_resolvers: ClassVar[dict[Any, Any]] = {}

    def construct_yaml_int(self, node: ScalarNode) -> int:
        text = str(self.construct_scalar(node))
        sign = -1 if text.startswith("-") else 1
        digits = text.lstrip("+-")
        base = {"0o": 8, "0x": 16}.get(digits[:2], 10)
        body = digits[2:] if base != 10 else digits
        # Python refuses to convert very long digit strings; past 20 digits it is out of range anyway.
        if len(body.lstrip("0")) > 20:
            shown = f"{text[:24]}... ({len(digits)} digits)"
            raise ConstructorError(None, None, f"the integer {shown} is outside the 64-bit range (-2^63 .. 2^63-1)", node.start_mark)
        try:
            value = sign * int(body, base)
        except ValueError:  # only an explicit !!int tag gets here with text that is no integer
            raise ConstructorError(None, None, f"expected an integer but found {text!r}", node.start_mark) from None
        if not -_INT64 <= value < _INT64:
            raise ConstructorError(None, None, f"the integer {text} is outside the 64-bit range (-2^63 .. 2^63-1)", node.start_mark)
        return value

    def construct_yaml_float(self, node: ScalarNode) -> float:
        text = str(self.construct_scalar(node))
        lowered = text.lower()
        if lowered.endswith(".inf"):
            return -math.inf if lowered.startswith("-") else math.inf
        if lowered == ".nan":
            return math.nan
        try:
            value = float(text)
        except ValueError:  # only an explicit !!float tag gets here with text that is no number
            raise ConstructorError(None, None, f"expected a number but found {text!r}", node.start_mark) from None
        if math.isinf(value):
            raise ConstructorError(None, None, f"the number {text} is beyond the float range (about 1.8e308)", node.start_mark)
        return value


for _tag, _pattern, _first in _CORE_RESOLVERS:
    _CoreLoader.add_implicit_resolver(_tag, re.compile(_pattern), _first)
_CoreLoader.add_constructor("tag:yaml.org,2002:int", _CoreLoader.construct_yaml_int)
_CoreLoader.add_constructor("tag:yaml.org,2002:float", _CoreLoader.construct_yaml_float)


def _where(node: Node) -> str:
    return f"line {node.start_mark.line + 1}, column {node.start_mark.column + 1}"


class _Shape:
    """One pass over a composed document: its problems, and its size with aliases expanded."""

    def __init__(self) -> None:
        self.problems: list[str] = []
        self.aliased = False  # some node is reached twice: the built values would be shared
        self._sizes: dict[int, int] = {}
        self._open: set[int] = set()

    def size(self, node: Node, key: str, depth: int) -> int:
        """The number of nodes under ``node`` with every alias expanded (each node is visited once)."""
        ident = id(node)
        if ident in self._open:
            raise InputError(f"{_where(node)}: {key}: a recursive alias (the value contains itself)")
        if ident in self._sizes:
            self.aliased = True
            return self._sizes[ident]
        if depth > MAX_DEPTH:
            raise InputError(f"{_where(node)}: {key}: nested more than {MAX_DEPTH} levels deep")
        self._open.add(ident)
        total = 1
        if isinstance(node, SequenceNode):
            for i, item in enumerate(node.value):
                total += self.size(item, f"{key}[{i}]", depth + 1)
        elif isinstance(node, MappingNode):
            first: dict[str, Node] = {}
            for key_node, value_node in node.value:
                name = self._key_name(key_node, key)
                if name is not None and name in first:
                    self.problems.append(
                        f"{_where(key_node)}: {self._join(key, name)}: duplicate key {name!r} "
                        f"(first given on line {first[name].start_mark.line + 1}); each key may appear once in a mapping"
                    )
                elif name is not None:
                    first[name] = key_node
                total += self.size(value_node, self._join(key, name if name is not None else "?"), depth + 1)
            total += len(node.value)  # the keys
        self._open.discard(ident)
        self._sizes[ident] = total
        if total > MAX_EXPANDED_NODES:
            raise InputError(
                f"{_where(node)}: {key}: aliases expand the document to more than {MAX_EXPANDED_NODES:,} values "
                "(an alias bomb?); write the values out or use fewer aliases"
            )
        return total

    def _key_name(self, key_node: Node, key: str) -> str | None:
        if isinstance(key_node, ScalarNode) and key_node.tag == _STR:
            return str(key_node.value)
        shown = key_node.value if isinstance(key_node, ScalarNode) else ("a mapping" if isinstance(key_node, MappingNode) else "a list")
        self.problems.append(f"{_where(key_node)}: {key}: the key {shown!r} is not text; keys are names (quote it if it is one)")
        return None

    @staticmethod
    def _join(key: str, name: str) -> str:
        return name if key == "(top level)" else f"{key}.{name}"


def copy_tree(value: Any) -> Any:
    """A copy of a tree of YAML values: every mapping and list new, the scalars shared.

    Several times faster than ``copy.deepcopy``, which matters when a batch copies its base for
    thousands of runs; and, unlike it, no list or mapping of the copy appears twice (aliases are
    expanded).
    """
    if isinstance(value, dict):
        return {k: copy_tree(v) for k, v in value.items()}
    if isinstance(value, list):
        return [copy_tree(v) for v in value]
    return value


def _unprintable(text: str, error: yaml.reader.ReaderError) -> str:
    """Where a character YAML does not allow (a NUL byte, another control character) is, and which."""
    line = text.count("\n", 0, error.position) + 1
    column = error.position - (text.rfind("\n", 0, error.position) + 1) + 1
    code = error.character if isinstance(error.character, int) else ord(error.character)
    what = "a NUL byte (U+0000)" if code == 0 else f"the control character U+{code:04X}"
    return f"line {line}, column {column}: invalid YAML: {what} is not allowed; a YAML file holds printable text only"


def read_yaml(path: Path | str) -> Any:
    """Parse a YAML file by the YAML 1.2 core schema, refusing hostile or ambiguous documents.

    Raises
    ------
    InputError
        A missing, unreadable or over-large file, a syntax error, a duplicate or non-text key,
        an alias bomb or recursive alias, a number out of range; every message names the file
        and the line.
    """
    path = Path(path)
    try:
        found = path.is_file()
    except OSError as error:  # a name too long for the file system, ...
        raise InputError(f"{path}: cannot read the file ({error.strerror or error})") from None
    if not found:
        raise InputError(f"{path}: file not found")
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise InputError(f"{path}: the file has {size:,} bytes; expected a YAML file of at most {MAX_FILE_BYTES // 2**20} MiB")
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(f"{path}: cannot read the file ({error})") from None
    try:
        loader = _CoreLoader(text)
    except yaml.reader.ReaderError as error:  # the reader checks every character before it parses
        raise InputError(f"{path}: {_unprintable(text, error)}") from None
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        shape = _Shape()
        shape.size(node, "(top level)", 0)
        if shape.problems:
            raise InputError(shape.problems)
        data = loader.construct_document(node)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f" line {mark.line + 1}, column {mark.column + 1}:" if mark else ""
        problem = getattr(error, "problem", None) or str(error)
        context = getattr(error, "context", None)
        if context and problem.startswith("but "):  # "but found another document" needs its first half
            problem = f"{context} {problem}"
        raise InputError(f"{path}:{where} invalid YAML: {problem}") from None
    except InputError as error:  # the document's shape or a constructor: each problem gets the file
        raise InputError([f"{path}: {p}" for p in error.problems]) from None
    except RecursionError:
        raise InputError(f"{path}: invalid YAML: nested too deeply (more than {MAX_DEPTH} levels)") from None
    finally:
        loader.dispose()
    return copy_tree(data) if shape.aliased else data
