"""Reading YAML files: one reader for scenarios, batches and coefficient files.

Problems are reported as :class:`~cosim.errors.InputError` naming the file, the line and the
column, never as a parser traceback.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from cosim.errors import InputError

__all__ = ["read_yaml"]


def read_yaml(path: Path) -> Any:
    """Parse a YAML file; a missing file or a syntax error is an InputError naming the line."""
    import yaml

    if not path.is_file():
        raise InputError(f"{path}: file not found")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(f"{path}: cannot read the file ({error})") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f" line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(error, "problem", None) or str(error)
        raise InputError(f"{path}:{where}: invalid YAML: {problem}") from None
