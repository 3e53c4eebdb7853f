"""A module imported on first use.

trimesh (with scipy.spatial and networkx behind it) takes about a second of CPU to import.
Commands that only read the database — ``teachbot sessions list``, the start screen — never
touch a mesh, so the modules that wrap trimesh hold a `LazyModule` instead of the module.
"""

from __future__ import annotations

import importlib
import threading
from types import ModuleType
from typing import Any

_LOCK = threading.Lock()


class LazyModule:
    """Stands for the module ``name`` and imports it when an attribute is first read.

    Unlike `importlib.util.LazyLoader` it never puts a half-made module in `sys.modules`,
    and two threads reading the first attribute at once both get the finished module.
    """

    def __init__(self, name: str) -> None:
        self._name = name
        self._module: ModuleType | None = None

    def __getattr__(self, attribute: str) -> Any:
        module = self._module
        if module is None:
            with _LOCK:
                module = self._module = importlib.import_module(self._name)
        return getattr(module, attribute)

    def __repr__(self) -> str:
        state = "imported" if self._module is not None else "not imported yet"
        return f"<LazyModule {self._name!r}, {state}>"
