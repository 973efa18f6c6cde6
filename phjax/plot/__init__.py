"""Figures, one submodule per part of the paper: ``curves`` (Figs 1-7), ``planner`` (Figs 9-11),
``replan`` (Fig. 12), ``fleet`` and ``sweep``.  Each function draws from a result object and
returns a matplotlib ``Figure``; nothing here runs at import time of :mod:`phjax`.

:func:`path` draws one path (a plan, a re-plan, a curve or samples) on one ``Axes`` and returns
the ``Axes``: the quick look.
"""

import importlib

_SUBMODULES = ("curves", "planner", "replan", "fleet", "sweep", "paths", "spatial")
_FUNCTIONS = {"path": "paths"}

__all__ = ["path", *_SUBMODULES]


def __getattr__(name):
    if name in _SUBMODULES:
        return importlib.import_module(f"phjax.plot.{name}")
    if name in _FUNCTIONS:
        return getattr(importlib.import_module(f"phjax.plot.{_FUNCTIONS[name]}"), name)
    raise AttributeError(f"module 'phjax.plot' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
