"""The ``[source]`` table of a case file: an expression ``G``, or a moving heat source.

::

    [source]
    type = "gaussian"          # "expression" (the default: key G), "gaussian", "goldak", "gaussian-flux"
    power = 200.0              # W (2D: W per metre of thickness), >= 0
    eta = 0.4                  # absorptivity, (0, 1]
    radius = 5e-4              # gaussian, gaussian-flux: the 1/e^2 radius r0
    path = "track.csv"         # a scan path file (t, x, y[, z], power), relative to the case file
    # path = {points = [[0, 0], [0.01, 0]], speed = 0.01, power = [1.0]}   (a polyline)
    # path = {x = "1e-3 + 0.01*t", y = "0", start = 0, end = 1}           (expressions of t)
    fraction = 0.25            # the source moves at most this fraction of its radius per step
    leaves = false             # true: the path may leave the domain

``goldak`` takes ``a_f``, ``a_r``, ``b``, ``c`` (3D), ``f_f``, ``f_r``, ``normal``; ``gaussian-flux``
takes ``radius`` and ``wall`` (a wall whose ``[boundary.<wall>]`` is a ``flux``: the moving flux is
added to its value). The objects are :mod:`fossph.sources`'; this module only reads the table.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..sources import ExpressionPath, GaussianFlux, GaussianSource, GoldakSource, ScanPath, polyline
from ..sources.heat import MovingSource
from .expressions import Expression
from .schema import boolean, check_keys, expression, fail, is_number, number, string, table

__all__ = ["SOURCE_TYPES", "moving_source"]

#: the values of ``source.type`` and each type's own keys
SOURCE_TYPES: dict[str, tuple[str, ...]] = {
    "expression": ("G",),
    "gaussian": ("radius",),
    "goldak": ("a_f", "a_r", "b", "c", "f_f", "f_r", "normal"),
    "gaussian-flux": ("radius", "wall"),
}
COMMON = ("type", "power", "eta", "fraction", "leaves", "path")


def moving_source(s: dict, axes: tuple[str, ...], base: Path, walls: tuple[str, ...]) -> MovingSource:
    """The moving source of a ``[source]`` table whose ``type`` is not ``"expression"``; relative
    scan-path files are read from ``base``; ``walls`` are the domain's walls."""
    kind = string(s["type"], "source.type", tuple(SOURCE_TYPES))
    check_keys(s, "source", (*COMMON, *SOURCE_TYPES[kind]), required=("path", *_required(kind, len(axes))))
    path = _path(s["path"], axes, base)
    kw: dict[str, Any] = {"power": number(s.get("power", 1.0), "source.power", nonnegative=True),
                          "eta": number(s.get("eta", 1.0), "source.eta", positive=True),
                          "fraction": number(s.get("fraction", 0.25), "source.fraction", positive=True),
                          "leaves": boolean(s.get("leaves", False), "source.leaves")}
    if kind == "goldak":
        for key in ("a_f", "a_r", "b", "c", "f_f", "f_r"):
            if key in s:
                kw[key] = number(s[key], f"source.{key}", positive=True)
        if "normal" in s:
            kw["normal"] = _vector(s["normal"], "source.normal", len(axes))
        return GoldakSource(path, **kw)
    radius = number(s["radius"], "source.radius", positive=True)
    if kind == "gaussian":
        return GaussianSource(path, radius, **kw)
    wall = string(s["wall"], "source.wall", walls)
    return GaussianFlux(path, radius, wall=wall, **kw)


def _required(kind: str, dim: int) -> tuple[str, ...]:
    if kind == "goldak":
        return ("a_f", "a_r", "b", "c") if dim == 3 else ("a_f", "a_r", "b")
    return ("radius", "wall") if kind == "gaussian-flux" else ("radius",)


def _vector(v: Any, field: str, dim: int) -> np.ndarray:
    if not isinstance(v, list) or len(v) != dim:
        raise fail(field, f"expected {dim} numbers")
    return np.array([number(c, f"{field}[{i}]") for i, c in enumerate(v)])


def _path(v: Any, axes: tuple[str, ...], base: Path):
    """``source.path``: a CSV file name, a polyline table (``points``) or expressions of t (one per axis)."""
    field, dim = "source.path", len(axes)
    if isinstance(v, str):
        f = Path(v) if Path(v).is_absolute() else base / v
        return ScanPath.from_csv(f, dim, field=field)
    v = table(v, field)
    if "points" in v:
        check_keys(v, field, ("points", "speed", "power", "start"), required=("points", "speed"))
        pts = v["points"]
        if not isinstance(pts, list) or len(pts) < 2:
            raise fail(f"{field}.points", "expected a list of at least 2 points")
        points = np.array([_vector(p, f"{field}.points[{i}]", dim) for i, p in enumerate(pts)])
        speed = _numbers(v["speed"], f"{field}.speed", positive=True)
        power = _numbers(v.get("power", 1.0), f"{field}.power")
        return polyline(points, speed, power, start=number(v.get("start", 0.0), f"{field}.start"), field=field)
    check_keys(v, field, (*axes, "power", "start", "end", "speed"), required=axes)
    exprs = [expression(v[a], f"{field}.{a}", ("t",)) for a in axes]
    on = expression(v.get("power", 1.0), f"{field}.power", ("t",))
    start = number(v.get("start", 0.0), f"{field}.start")
    end = number(v["end"], f"{field}.end") if "end" in v else np.inf
    fastest = number(v["speed"], f"{field}.speed", nonnegative=True) if "speed" in v else None

    def centre(t: float) -> list[float]:
        return [_at(e, t) for e in exprs]

    return ExpressionPath(centre, (lambda t: _at(on, t)) if isinstance(on, Expression) else on,
                          start=start, end=end, speed=fastest, field=field)


def _numbers(v: Any, field: str, positive: bool = False) -> float | list[float]:
    if isinstance(v, list):
        return [number(c, f"{field}[{i}]", positive=positive, nonnegative=not positive) for i, c in enumerate(v)]
    if not is_number(v):
        raise fail(field, "expected a number or a list of numbers (one per segment)")
    return number(v, field, positive=positive, nonnegative=not positive)


def _at(value: float | Expression, t: float) -> float:
    if isinstance(value, float):
        return value
    return float(np.asarray(value.finite(t=np.array([float(t)])), dtype=float).ravel()[0])
