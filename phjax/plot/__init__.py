"""Figures, one submodule per part of the paper: ``curves`` (Figs 1-7), ``planner`` (Figs 9-11),
``replan`` (Fig. 12), ``fleet`` and ``sweep``.  Each function draws from a result object and
returns a matplotlib ``Figure``; nothing here runs at import time of :mod:`phjax`."""

import importlib

_SUBMODULES = ("curves", "planner", "replan", "fleet", "sweep")


def __getattr__(name):
    if name in _SUBMODULES:
        return importlib.import_module(f"phjax.plot.{name}")
    raise AttributeError(f"module 'phjax.plot' has no attribute {name!r}")
