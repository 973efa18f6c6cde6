"""``--json OUT`` of the benchmark scripts that otherwise only print: what they print, as one JSON
file (``docs/scripts/doc_numbers.py`` reads it; an infinite gap is written ``Infinity``)."""

from __future__ import annotations

import json


def add_json_argument(ap, what: str) -> None:
    """The ``--json OUT`` option of an ``argparse`` parser; ``what``: what the file holds."""
    ap.add_argument("--json", default=None, metavar="OUT", help=f"write {what} to OUT")


def write_json(path, data) -> None:
    """Write ``data`` to ``path`` when ``path`` is given (``--json`` not given: nothing)."""
    if path:
        with open(path, "w") as fh:
            json.dump(data, fh, indent=1)
