"""The notebooks: each runs top to bottom (any error or failed assert fails) at small settings
(``PHJAX_FAST=1``, default set; the compile-heavy ones are slow, see ``conftest.HEAVY``) and at
full settings (slow set); the stored copies carry their outputs with inline figures; the
``[notebooks]`` extra installs everything they import."""

from __future__ import annotations

import ast
import os
import re
import sys
from pathlib import Path

import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
IDS = [p.stem for p in NOTEBOOKS]
#: folders a notebook adds to ``sys.path`` for its helper modules
LOCAL = [ROOT / "benchmarks", ROOT / "docs" / "scripts"]
#: import name -> distribution name, where they differ
DISTRIBUTION = {"IPython": "ipython", "mpl_toolkits": "matplotlib", "PIL": "pillow", "evosax": "evosax"}


def _read(path):
    nbformat = pytest.importorskip("nbformat")
    return nbformat.read(path, as_version=4)


def _execute(path, monkeypatch, fast: bool):
    nbclient = pytest.importorskip("nbclient")
    if fast:
        monkeypatch.setenv("PHJAX_FAST", "1")
    else:
        monkeypatch.delenv("PHJAX_FAST", raising=False)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("JAX_PLATFORMS", os.environ.get("JAX_PLATFORMS", "cpu"))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    # a notebook that enables phjax's compilation cache shares the suite's (conftest.py)
    cache = os.environ.get("PHJAX_TEST_CACHE", os.path.expanduser("~/.cache/phjax-jax-tests"))
    monkeypatch.setenv("PHJAX_CACHE_DIR", cache)
    nb = _read(path)
    client = nbclient.NotebookClient(
        nb, timeout=1800, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}}
    )
    client.execute()  # raises CellExecutionError with the failing cell's traceback


def test_there_are_notebooks():
    assert len(NOTEBOOKS) >= 6 and NOTEBOOKS[0].stem == "00_quickstart"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=IDS)
def test_notebook_runs(path, monkeypatch):
    _execute(path, monkeypatch, fast=True)


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=IDS)
def test_notebook_runs_at_full_settings(path, monkeypatch):
    _execute(path, monkeypatch, fast=False)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=IDS)
def test_stored_notebook_has_outputs_and_inline_figures(path):
    nb = _read(path)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.get("execution_count") for c in code), "stored without running every cell"
    pngs = [o for c in code for o in c.outputs if "image/png" in o.get("data", {})]
    assert pngs, "no inline figure stored"
    assert not any(o.get("output_type") == "error" for c in code for o in c.outputs)
    for c in code:
        # `%matplotlib inline` (figures stored in the notebook) is fine; forcing a backend is not
        assert not re.search(r"matplotlib\.use\(|%matplotlib (?!inline)", c.source), "the notebook forces a backend"


def _imports(source: str) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split(".")[0])
    return out


def _requirement_names(reqs) -> set[str]:
    return {re.split(r"[<>=\[ ;]", r, maxsplit=1)[0].lower() for r in reqs}


def test_notebooks_extra_installs_every_import():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    have = _requirement_names(project["dependencies"]) | _requirement_names(
        project["optional-dependencies"]["notebooks"]
    )
    have |= {"phjax", "ipython", "ipykernel"}  # ipykernel (in the extra) brings IPython
    assert "jupyter" in have and "cma" in have
    seen, todo, missing = set(), [], {}
    for path in NOTEBOOKS:
        src = "\n".join(c.source for c in _read(path).cells if c.cell_type == "code")
        todo += [(m, path.stem) for m in _imports("\n".join(line for line in src.splitlines()
                                                             if not line.lstrip().startswith(("%", "!"))))]
    while todo:
        mod, where = todo.pop()
        if mod in seen or mod in sys.stdlib_module_names:
            continue
        seen.add(mod)
        local = [d / f"{mod}.py" for d in LOCAL if (d / f"{mod}.py").is_file()]
        if local:  # a helper module of the repository: what it imports counts too
            todo += [(m, f"{where} via {mod}") for m in _imports(local[0].read_text())]
        elif DISTRIBUTION.get(mod, mod).lower().replace("_", "-") not in have:
            missing[mod] = where
    assert not missing, f"imported by the notebooks but not installed by phjax[notebooks]: {missing}"
