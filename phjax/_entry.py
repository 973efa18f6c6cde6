"""Compiled entry points whose traced programs are kept on disk beside the compilation cache.

JAX's persistent compilation cache keeps the *compiled* executable, keyed by the lowered program;
finding it still takes tracing the Python code and lowering it, which for phjax's entry points
(a whole EDA run, a re-planning encounter) costs several seconds a process.  An
:class:`EntryPoint` behaves as ``jax.jit(fun, static_argnames=...)`` and, while the compilation
cache is on (:func:`phjax.enable_compilation_cache`), also keeps each program it lowers as a
:class:`jax.export.Exported` in ``<cache>/programs/``, keyed by everything the trace depends on:
phjax's source (a hash of every module), the jax and jaxlib versions, the backend, the
``jax_enable_x64`` flag, the static arguments and the shapes and dtypes of the others.  A later
process loads the program (milliseconds) and compiles it from the compilation cache, with no
tracing; the results are bit for bit those of the plain ``jit`` (the same program).

An entry point whose programs are *latency-bound* (``latency_bound``: one problem, a few
curves per step, where a call's time is the launch of its kernels, not their arithmetic)
compiles them with :data:`LATENCY_OPTIONS`: XLA's elemental CPU code generator instead of its
fusion emitters, which compiles such a program in about half the time and memory and runs it
as fast; a large batch, whose kernels are vectorised by the fusion emitters, keeps the default
(``docs/runtime.md``).  XLA's elemental code generator is sensitive to the form of a program
(the exported program and the plain ``jit``'s can differ in their last bits), so a latency-bound
call always runs its exported program, kept in memory where it has no file: with the cache on
or off, the same bits.

A static argument that cannot be named stably across processes (a user's function or lambda,
an object whose ``repr`` carries an address) keeps the call on the plain ``jit``, as does a
call under an outer transformation (tracers among the arguments).  A program file that cannot
be read is replaced; one that cannot be written is skipped.  ``docs/runtime.md`` has the design.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import inspect
import math
import os
import pickle
import threading

import jax

__all__ = ["EntryPoint", "entry_point", "programs_dir", "latency_options", "one_problem", "LATENCY_OPTIONS",
           "PROGRAMS_SUBDIR"]

PROGRAMS_SUBDIR = "programs"
_LOCK = threading.Lock()

#: XLA compiler options of latency-bound programs (see the module docstring): the elemental
#: code generator.  Used where this jaxlib knows the option (:func:`latency_options`).
LATENCY_OPTIONS = (("xla_cpu_use_fusion_emitters", False),)


def one_problem(batch, **_) -> bool:
    """The ``latency_bound`` rule of the planners' entry points: the call plans one problem
    (static ``batch`` of size 1)."""
    return math.prod(batch) == 1


@functools.cache
def latency_options() -> tuple:
    """:data:`LATENCY_OPTIONS`, or ``()`` where this jaxlib does not know them (a trivial program
    compiled with them once per process tells)."""
    try:
        jax.jit(lambda x: x + 1, compiler_options=dict(LATENCY_OPTIONS)).lower(0.0).compile()
    except Exception:  # noqa: BLE001 - an unknown option: compile with the defaults
        return ()
    return LATENCY_OPTIONS


class _Unstable(Exception):
    """A static argument with no name that holds across processes."""


def _stable(obj) -> str:
    """A canonical text for a static argument, or :class:`_Unstable`."""
    if obj is None or isinstance(obj, (bool, int, float, str, bytes)):
        return repr(obj)
    if isinstance(obj, (tuple, list)):
        items = ",".join(_stable(o) for o in obj)
        if hasattr(obj, "_fields"):  # a NamedTuple
            return f"{_type_name(type(obj))}({items})"
        return f"{type(obj).__name__}({items})"
    if isinstance(obj, dict):
        return "{" + ",".join(f"{_stable(k)}:{_stable(v)}" for k, v in sorted(obj.items(), key=repr)) + "}"
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        fields = ",".join(f"{f.name}={_stable(getattr(obj, f.name))}" for f in dataclasses.fields(obj))
        return f"{_type_name(type(obj))}({fields})"
    if isinstance(obj, functools.partial):
        kw = _stable(dict(obj.keywords))
        return f"partial({_stable(obj.func)},{_stable(obj.args)},{kw})"
    if isinstance(obj, type) or callable(obj):
        return _type_name(obj)
    try:
        import numpy as np

        if isinstance(obj, np.dtype):
            return f"dtype({obj.str})"
    except ImportError:  # pragma: no cover
        pass
    raise _Unstable(type(obj).__name__)


def _type_name(obj) -> str:
    """``module:qualname`` of a phjax function or class (covered by the source hash), else
    :class:`_Unstable`."""
    module = getattr(obj, "__module__", None) or ""
    qualname = getattr(obj, "__qualname__", None) or ""
    if not (module == "phjax" or module.startswith("phjax.")) or "<" in qualname:
        raise _Unstable(f"{module}:{qualname}")
    return f"{module}:{qualname}"


@functools.cache
def _source_hash() -> str:
    """A hash of phjax's source: any change to any module gives new program keys."""
    root = os.path.dirname(os.path.abspath(__file__))
    h = hashlib.sha256()
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = sorted(d for d in dirnames if d != "__pycache__")
        for name in sorted(filenames):
            if name.endswith(".py"):
                path = os.path.join(dirpath, name)
                h.update(os.path.relpath(path, root).encode())
                with open(path, "rb") as fh:
                    h.update(fh.read())
    return h.hexdigest()


def programs_dir() -> str | None:
    """Where the programs are kept in this process (``<compilation cache>/programs``), or None
    while the compilation cache is off."""
    from phjax.runtime import compilation_cache_dir

    base = compilation_cache_dir()
    return None if base is None else os.path.join(base, PROGRAMS_SUBDIR)


def _aval_key(x):
    aval = jax.typeof(x)
    return (tuple(aval.shape), str(aval.dtype), bool(getattr(aval, "weak_type", False)))


class EntryPoint:
    """``jax.jit(fun, static_argnames=...)`` with its lowered programs kept on disk while the
    compilation cache is on (see the module docstring).  ``trace`` and ``lower`` are the plain
    ``jit``'s, with the call's compiler options."""

    def __init__(self, fun, static_argnames=(), latency_bound=None):
        self._fun = fun
        self._static = tuple(static_argnames)
        self._jit = jax.jit(fun, static_argnames=self._static)
        self._latency_bound = latency_bound
        self._jits = {(): self._jit}
        self._calls: dict = {}
        params = list(inspect.signature(fun).parameters.values())
        # static arguments that may come by position, by their position (as jit maps them)
        self._static_pos = sorted(
            (i, p.name) for i, p in enumerate(params)
            if p.name in self._static and p.kind is inspect.Parameter.POSITIONAL_OR_KEYWORD
        )  # fmt: skip
        self.name = f"{fun.__module__}:{fun.__qualname__}"
        functools.update_wrapper(self, fun)

    def trace(self, *args, **kwargs):
        return self._jit_of({k: kwargs[k] for k in self._static if k in kwargs})[0].trace(*args, **kwargs)

    def lower(self, *args, **kwargs):
        return self._jit_of({k: kwargs[k] for k in self._static if k in kwargs})[0].lower(*args, **kwargs)

    def __call__(self, *args, **kwargs):
        if self._static_pos and len(args) > self._static_pos[0][0]:
            return self._jit(*args, **kwargs)  # a static argument by position: keep jit's rules
        static = {k: kwargs.pop(k) for k in self._static if k in kwargs}
        jit, options = self._jit_of(static)
        folder = programs_dir()
        if folder is None and not options:
            return jit(*args, **kwargs, **static)
        leaves, tree = jax.tree.flatten((args, kwargs))
        if any(isinstance(x, jax.core.Tracer) for x in leaves):  # inlined in the outer program,
            return self._jit(*args, **kwargs, **static)  # which has its own options
        try:
            memo = (tuple(sorted(static.items())), tree, tuple(_aval_key(x) for x in leaves), folder)
            call = self._calls.get(memo)
        except TypeError:  # an unhashable static argument: jit raises its own error
            return jit(*args, **kwargs, **static)
        if call is None:
            call = self._program(folder, static, args, kwargs, memo, jit, options)
            self._calls[memo] = call
        return call(*args, **kwargs)

    def _jit_of(self, static):
        """``(jit, options)`` of a call with these static arguments: they pick the compiler
        options (:meth:`_options`)."""
        options = self._options(static)
        jit = self._jits.get(options)
        if jit is None:
            jit = self._jits[options] = jax.jit(self._fun, static_argnames=self._static,
                                                compiler_options=dict(options))  # fmt: skip
        return jit, options

    def _options(self, static) -> tuple:
        """The compiler options of a call with these static arguments (see the module docstring)."""
        if not self._latency_bound:
            return ()
        if self._latency_bound is True:
            return latency_options()
        try:
            bound = self._latency_bound(**static)
        except TypeError:  # a missing or unhashable static argument: jit raises its own error
            return ()
        return latency_options() if bound else ()

    def _program(self, folder, static, args, kwargs, memo, jit, options):
        """The compiled call for one key: the program from disk, else traced, exported, kept.
        Without a name for it (the cache off, or an unstable static argument) a latency-bound
        call's program is exported and kept in memory, any other call takes the plain ``jit``."""
        path = None if folder is None else self._path(folder, static, memo)
        exported = None if path is None else _load(path)
        if exported is None:
            if path is None and not options:
                return functools.partial(jit, **static)
            fixed = functools.partial(self._fun, **static)
            try:
                exported = jax.export.export(jax.jit(fixed))(*args, **kwargs)
            except Exception:  # noqa: BLE001 - not exportable (a user's callback): the plain jit
                return functools.partial(jit, **static)
            if path is not None:
                _save(path, exported)
        return jax.jit(exported.call, compiler_options=dict(options))

    def _path(self, folder, static, memo):
        """Where the program of one key is kept, or None (a static argument with no stable name)."""
        try:
            text = "|".join([
                self.name, _source_hash(), jax.__version__, _jaxlib_version(), jax.default_backend(),
                str(bool(jax.config.jax_enable_x64)), _stable(static), str(memo[1]), repr(memo[2]),
            ])  # fmt: skip
        except _Unstable:
            return None
        digest = hashlib.sha256(text.encode()).hexdigest()[:32]
        return os.path.join(folder, f"{self._fun.__name__}-{digest}.pkl")


def _jaxlib_version() -> str:
    try:
        import jaxlib

        return jaxlib.__version__
    except (ImportError, AttributeError):  # pragma: no cover
        return "?"


def _load(path):
    """The program kept at ``path``, or None (absent or unreadable: it is made again)."""
    try:
        with open(path, "rb") as fh:
            exported = pickle.load(fh)
    except FileNotFoundError:
        return None
    except Exception:  # noqa: BLE001 - a damaged or stale file is only a cache miss
        return None
    return exported if isinstance(exported, jax.export.Exported) else None


def _save(path, exported) -> None:
    """Keep ``exported`` at ``path`` (atomically); a directory that cannot be written is skipped."""
    exported = dataclasses.replace(exported, _get_vjp=None)  # a closure: not picklable, not needed
    try:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        tmp = f"{path}.{os.getpid()}.{threading.get_ident()}.tmp"
        with _LOCK, open(tmp, "wb") as fh:
            pickle.dump(exported, fh, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(tmp, path)
    except (OSError, pickle.PicklingError, TypeError, AttributeError):
        try:
            os.remove(tmp)
        except (OSError, UnboundLocalError):
            pass


def entry_point(fun=None, *, static_argnames=(), latency_bound=None):
    """Decorator: ``fun`` as an :class:`EntryPoint` (use like ``partial(jax.jit, static_argnames=...)``).

    ``latency_bound``: None, True (every call) or ``(**static arguments) -> bool``
    (:func:`one_problem`): whether the call's program is latency-bound (compiled with
    :func:`latency_options`)."""
    if fun is None:
        return functools.partial(entry_point, static_argnames=static_argnames, latency_bound=latency_bound)
    return EntryPoint(fun, static_argnames, latency_bound)
