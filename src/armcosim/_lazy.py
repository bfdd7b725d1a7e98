"""``np``: numpy, imported on first use, for modules that the command line's start-up imports
(the papers' offers: figures, metrics) so ``armcosim --help`` does not pay for numpy."""
from __future__ import annotations

import importlib
from typing import Any

__all__ = ["np"]


class _LazyModule:
    def __init__(self, name: str):
        self._name = name
        self._module = None

    def __getattr__(self, attr: str) -> Any:
        if self._module is None:
            self._module = importlib.import_module(self._name)
        return getattr(self._module, attr)

    def __repr__(self) -> str:
        return f"<lazy module {self._name!r}{' (imported)' if self._module is not None else ''}>"


np = _LazyModule("numpy")
