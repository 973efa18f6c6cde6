"""Subcommands of the ``phjax`` command line (one module each, see :mod:`phjax.cli`)."""
