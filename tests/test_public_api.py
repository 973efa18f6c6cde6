"""The public surface: every name of ``phjax.__all__`` resolves, the capabilities are functions (not
modules of the same name), and every ``phjax.<name>(...)`` call of the README's tour names a callable
whose signature accepts the arguments used there."""

import ast
import importlib
import inspect
import re
import subprocess
import sys
import types
from pathlib import Path

import pytest

import phjax

README = Path(__file__).resolve().parents[1] / "README.md"
#: the capabilities the README's tour calls as top-level functions
CAPABILITIES = ("plan", "replan", "sweep", "plan_fleet", "write_mission")


def _tour_blocks() -> list[str]:
    text = README.read_text()
    start = text.index("\n## Tour")
    end = text.index("\n## ", start + 1)
    return re.findall(r"```python\n(.*?)```", text[start:end], flags=re.S)


def _aliases(trees) -> dict[str, object]:
    """Names bound by the tour's imports of phjax (``import phjax``, ``from phjax[.mod] import x``)."""
    names: dict[str, object] = {}
    for tree in trees:
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for a in node.names:
                    if a.name == "phjax" or a.name.startswith("phjax."):
                        names[a.asname or a.name.split(".")[0]] = phjax
            elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "phjax":
                mod = importlib.import_module(node.module)
                for a in node.names:  # as Python does: an attribute, else a submodule
                    value = getattr(mod, a.name, None)
                    if value is None:
                        value = importlib.import_module(f"{node.module}.{a.name}")
                    names[a.asname or a.name] = value
    return names


def _resolve(func: ast.expr, names: dict[str, object]):
    """The object a call's ``func`` names, when it is rooted in a phjax alias; else None."""
    chain = []
    while isinstance(func, ast.Attribute):
        chain.append(func.attr)
        func = func.value
    if not isinstance(func, ast.Name) or func.id not in names:
        return None, None
    obj, dotted = names[func.id], func.id
    for attr in reversed(chain):
        obj, dotted = getattr(obj, attr), f"{dotted}.{attr}"
    return obj, dotted


def _tour_calls():
    trees = [ast.parse(block) for block in _tour_blocks()]
    names = _aliases(trees)
    calls = []
    for tree in trees:
        for node in ast.walk(tree):
            if isinstance(node, ast.Call):
                obj, dotted = _resolve(node.func, names)
                if dotted is not None:
                    calls.append((dotted, obj, node))
    return calls


def test_the_tour_is_found():
    blocks = _tour_blocks()
    assert len(blocks) >= 6
    called = {dotted for dotted, _, _ in _tour_calls()}
    for name in CAPABILITIES:
        assert f"phjax.{name}" in called, f"the README tour no longer calls phjax.{name}"


@pytest.mark.parametrize("dotted, obj, node", _tour_calls(), ids=lambda v: v if isinstance(v, str) else "")
def test_every_tour_call_accepts_its_arguments(dotted, obj, node):
    assert not isinstance(obj, types.ModuleType), f"{dotted} is a module, not a function"
    assert callable(obj), f"{dotted} is not callable"
    if any(isinstance(a, ast.Starred) for a in node.args) or any(k.arg is None for k in node.keywords):
        pytest.skip("*args / **kwargs in the call")
    sig = inspect.signature(obj)
    try:
        sig.bind(*[None] * len(node.args), **{k.arg: None for k in node.keywords})
    except TypeError as exc:
        pytest.fail(f"README calls {dotted}({ast.unparse(node)[len(dotted) + 1 :]}: {exc}")


@pytest.mark.parametrize("name", CAPABILITIES)
def test_capabilities_are_functions_even_after_their_modules_load(name):
    importlib.import_module("phjax.replanning")
    importlib.import_module("phjax.sweeps")
    obj = getattr(phjax, name)
    assert callable(obj) and not isinstance(obj, types.ModuleType), f"phjax.{name} is {obj!r}"


def test_every_public_name_resolves_and_dir_lists_it():
    listed = set(dir(phjax))
    for name in phjax.__all__:
        assert name in listed
        getattr(phjax, name)
    modules = {n for n in phjax.__all__ if isinstance(getattr(phjax, n), types.ModuleType)}
    functions = {n for n in phjax.__all__ if callable(getattr(phjax, n)) and n not in modules}
    assert not modules & functions
    # no submodule file shadows a public function's name
    pkg = Path(phjax.__file__).parent
    submodules = {p.stem for p in pkg.glob("*.py")} | {p.name for p in pkg.iterdir() if p.is_dir()}
    assert not submodules & functions, submodules & functions


def test_import_phjax_and_dir_load_no_jax():
    code = "import sys, phjax\nnames = dir(phjax)\nprint('plan' in names, 'jax' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["True", "False"]
