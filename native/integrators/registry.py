"""The table of available integrators. A method appears here only once it is implemented."""
from __future__ import annotations

INTEGRATORS = {}


def register(name):
    def deco(fn):
        INTEGRATORS[name] = fn
        return fn
    return deco


def _load():
    # Importing the modules registers them.
    from . import pt, acp, comparisons_acp  # noqa: F401
    from . import ftv, comparisons_ftv  # noqa: F401


_load()
