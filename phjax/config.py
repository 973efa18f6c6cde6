"""TOML configuration files: loading and schema checks that name the bad key.

A schema is a dict mapping each allowed key to either a nested schema (a TOML table) or a
:class:`Field`.  :func:`load_config` reads a file, rejects unknown keys, wrong types and bad
values with a ``ValueError`` that names the dotted key (``"planner.n_pop"``), and fills defaults.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["Field", "REQUIRED", "SEED", "climb_field", "load_config", "parse_config", "read_toml"]


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


#: Marker default for keys that must be present.
REQUIRED: Any = _Required()


@dataclass(frozen=True)
class Field:
    """One config value.

    Attributes:
      kind: ``float``, ``int``, ``bool``, ``str``, ``"pose"`` (3 numbers ``x, y, heading``),
        ``"pose3d"`` (5 numbers ``x, y, z, heading, flight_path_angle``), ``"point"`` (2 numbers),
        ``"points"`` (a non-empty list of points), ``"floats"`` (a non-empty list of numbers),
        ``"angles"`` (a non-empty list of angles), ``"poses"`` / ``"poses3d"`` (a non-empty list of
        poses) or ``"list"`` (any non-empty list, items checked by ``check``).
      default: value when absent, or :data:`REQUIRED`.
      check: optional predicate on the converted value, with ``why`` as the message.
      angle: poses/angles may be given in degrees with a ``_deg`` suffix on the key.
    """

    kind: Any
    default: Any = REQUIRED
    check: Callable[[Any], bool] | None = None
    why: str = ""


#: The PRNG seed of a config: an integer in ``[0, 2**32 - 1]`` (it seeds ``jax.random.key``, whose
#: seed must fit in uint32 to mean the same key with and without x64).
SEED = Field(int, 0, lambda v: 0 <= v < 2**32, "must be an integer in [0, 2**32 - 1] (uint32)")


def climb_field(default: Any) -> Field:
    """The climb bounds of a 3D scenario: ``[gamma_min, gamma_max]`` in radians (``climb_deg``: in
    degrees) with ``-pi/2 <= gamma_min < gamma_max <= pi/2``."""
    half = math.pi / 2 + 1e-12
    return Field("angles", default, lambda v: len(v) == 2 and -half <= v[0] < v[1] <= half,
                 "must be [gamma_min, gamma_max] with -90 deg <= gamma_min < gamma_max <= 90 deg")  # fmt: skip


def names_3d(data: dict, section: str, markers=("climb", "climb_deg"), poses=("start", "goal")) -> bool:
    """Whether the raw (parsed TOML) ``[section]`` of a config describes a 3D scenario: it names
    one of ``markers``, or its first pose under ``poses`` (or their ``_deg`` forms; the first of a
    list of poses) has five numbers."""
    sec = data.get(section, {}) if isinstance(data, dict) else {}
    if not isinstance(sec, dict):
        return False
    if any(k in sec for k in markers):
        return True
    for key in poses:
        for k in (key, key + "_deg"):
            pose = sec.get(k)
            if isinstance(pose, list) and pose and isinstance(pose[0], list):
                pose = pose[0]
            if isinstance(pose, list):
                return len(pose) == 5
    return False


def read_toml(path: str | Path) -> dict:
    """Read a TOML file; a missing file or a syntax error names the path."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"config file {str(path)!r} is a directory, not a TOML file")
    if not path.is_file():
        raise ValueError(f"config file {str(path)!r} does not exist")
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"config file {str(path)!r} is not valid TOML: {exc}") from exc


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _numbers(key: str, x: Any, n: int | None) -> list[float]:
    if not isinstance(x, (list, tuple)) or not all(_is_number(v) for v in x):
        raise ValueError(f"{key} must be a list of numbers, got {x!r}")
    if n is not None and len(x) != n:
        raise ValueError(f"{key} must have {n} numbers, got {len(x)}: {x!r}")
    if n is None and len(x) == 0:
        raise ValueError(f"{key} must not be empty")
    vals = [float(v) for v in x]
    if not all(math.isfinite(v) for v in vals):
        raise ValueError(f"{key} must be finite, got {x!r}")
    return vals


#: Numbers of a pose kind, their names, and the list kind of each pose kind.
_POSE_WIDTH = {"pose": 3, "pose3d": 5}
_POSE_PARTS = {"pose": "x, y, heading", "pose3d": "x, y, z, heading, flight_path_angle"}
_POSES_OF = {"poses": "pose", "poses3d": "pose3d"}


def _pose_radians(pose: list[float]) -> list[float]:
    """A pose with its angles (heading; flight-path angle of a 3D pose) from degrees to radians."""
    n = 2 if len(pose) == 3 else 3
    return [*pose[:n], *(math.radians(a) for a in pose[n:])]


def _convert(key: str, field: Field, x: Any) -> Any:
    kind = field.kind
    if kind is float:
        if not _is_number(x) or not math.isfinite(float(x)):
            raise ValueError(f"{key} must be a finite number, got {x!r}")
        return float(x)
    if kind is int:
        if not isinstance(x, int) or isinstance(x, bool):
            raise ValueError(f"{key} must be an integer, got {x!r}")
        if not -(2**63) <= x < 2**63:
            raise ValueError(f"{key} = {x} does not fit in a 64-bit integer")
        return int(x)
    if kind is bool:
        if not isinstance(x, bool):
            raise ValueError(f"{key} must be true or false, got {x!r}")
        return x
    if kind is str:
        if not isinstance(x, str):
            raise ValueError(f"{key} must be a string, got {x!r}")
        return x
    if kind in _POSE_WIDTH:
        return _numbers(key, x, _POSE_WIDTH[kind])
    if kind == "point":
        return _numbers(key, x, 2)
    if kind == "points":
        if not isinstance(x, list) or len(x) == 0:
            raise ValueError(f"{key} must be a non-empty list of [x, y] points, got {x!r}")
        return [_numbers(f"{key}[{i}]", v, 2) for i, v in enumerate(x)]
    if kind in ("floats", "angles"):
        return _numbers(key, x, None)
    if kind in _POSES_OF:
        pose = _POSES_OF[kind]
        if not isinstance(x, list) or len(x) == 0:
            raise ValueError(f"{key} must be a non-empty list of [{_POSE_PARTS[pose]}] poses, got {x!r}")
        return [_numbers(f"{key}[{i}]", v, _POSE_WIDTH[pose]) for i, v in enumerate(x)]
    if kind == "list":
        if not isinstance(x, list) or len(x) == 0:
            raise ValueError(f"{key} must be a non-empty list, got {x!r}")
        return x
    raise TypeError(f"unknown field kind {kind!r} for {key}")  # pragma: no cover


def parse_config(data: Mapping[str, Any], schema: Mapping[str, Any], prefix: str = "") -> dict:
    """Check ``data`` against ``schema`` (see module docstring) and return a filled copy.

    A key ``name_deg`` is accepted in place of an angle-valued key ``name`` given in radians;
    for pose fields the ``_deg`` form converts the heading (and a 3D pose's flight-path angle)
    from degrees, for ``"angles"`` every number.  A check that fails on a ``_deg`` value names
    that key and the value as written.
    """
    if not isinstance(data, Mapping):
        raise ValueError(f"{prefix.rstrip('.') or 'config'} must be a table, got {data!r}")
    out: dict[str, Any] = {}
    seen = set()
    for key, spec in schema.items():
        full = prefix + key
        if isinstance(spec, Mapping):
            sub = data.get(key, {})
            seen.add(key)
            out[key] = parse_config(sub, spec, full + ".")
            continue
        deg_key = key + "_deg"
        if key in data and deg_key in data:
            raise ValueError(f"give either {full} or {prefix + deg_key}, not both")
        if deg_key in data:
            seen.add(deg_key)
            named, written = prefix + deg_key, data[deg_key]
            val = _convert(named, spec, written)
            if spec.kind in _POSE_WIDTH:
                val = _pose_radians(val)
            elif spec.kind in _POSES_OF:
                val = [_pose_radians(p) for p in val]
            elif spec.kind == "angles":
                val = [math.radians(a) for a in val]
            elif spec.kind is float:
                val = math.radians(val)
            else:
                raise ValueError(f"{prefix + deg_key}: {full} is not an angle")
        elif key in data:
            seen.add(key)
            named, written = full, data[key]
            val = _convert(full, spec, written)
        elif spec.default is REQUIRED:
            raise ValueError(f"{full} is required")
        else:
            named, written = full, None
            val = spec.default
        if spec.check is not None and val is not None and not spec.check(val):
            raise ValueError(f"{named} {spec.why or 'is invalid'}, got {val if written is None else written!r}")
        out[key] = val
    unknown = sorted(set(data) - seen)
    if unknown:
        allowed = sorted(schema)
        raise ValueError(f"unknown key {prefix + unknown[0]!r} (allowed here: {', '.join(allowed)})")
    return out


def load_config(path: str | Path, schema: Mapping[str, Any]) -> dict:
    """:func:`read_toml` then :func:`parse_config`."""
    return parse_config(read_toml(path), schema)
