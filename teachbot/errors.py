"""Exceptions shared by every layer.

`InputError` marks a problem with something the user gave us (a file, a model name, an
option value).  The CLI turns it into one line on stderr and exit code 2; every other
exception is a bug or an environment failure (exit code 1).
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad input from the user: a malformed file, an unknown name, an invalid value."""


class SceneFormatError(InputError):
    """A scene file that cannot be parsed; the message names the file and the field."""

    def __init__(self, path: object, field: str | None, problem: str) -> None:
        where = f"{path}" if field is None else f"{path}: field '{field}'"
        super().__init__(f"{where}: {problem}")
        self.path = path
        self.field = field
        self.problem = problem


class ModelLoadError(InputError):
    """An object model (mesh file or built-in name) that cannot be loaded."""
