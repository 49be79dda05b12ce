"""Figures of fossph results (PNG by default, GIF for animations).

matplotlib is optional (``pip install 'fossph[plot]'``) and imported only
inside these functions.  Figures are built with the object-oriented API on an
Agg canvas (``matplotlib.figure.Figure`` + ``FigureCanvasAgg``), so nothing
here touches pyplot's global state or the user's chosen backend, and no
figure is left open.  Every file is written atomically; the format follows the
file extension (``.png`` unless another extension matplotlib knows is given;
no extension means PNG).

Argument order, as specified:

* ``plot_profiles_1d(path, x, times, temperatures, exact=None, ...)``
* ``plot_contours_2d(path, points, temperatures, times, ...)`` -- note
  temperatures *before* times here;
* ``plot_probes(path, times, probes, ...)``
* ``plot_convergence(path, sizes, errors, orders=None, ...)``
* ``animate_2d(path, points, times, temperatures, ...)``
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fossph.errors import FossphError, InputError
from fossph.io.atomic import atomic_save

from ..geometry import spread_subset

__all__ = [
    "plot_profiles_1d",
    "plot_contours_2d",
    "plot_probes",
    "plot_convergence",
    "animate_2d",
    "fit_order",
    "DPI",
]

DPI = 120


# -- matplotlib plumbing -----------------------------------------------------------


def _mpl() -> Any:
    try:
        import matplotlib
        import matplotlib.figure  # noqa: F401
        from matplotlib.backends import backend_agg  # noqa: F401
    except ImportError:
        raise FossphError("plots need matplotlib: pip install 'fossph[plot]'") from None
    return matplotlib


def _figure(width: float, height: float) -> Any:
    _mpl()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, path: str | os.PathLike[str]) -> Path:
    p = Path(path)
    fmt = p.suffix[1:].lower() or "png"
    supported = fig.canvas.get_supported_filetypes()
    if fmt not in supported:
        raise InputError(
            f"cannot save figure {p}: unknown image format {fmt!r} (use one of {', '.join(sorted(supported))})"
        )
    return atomic_save(p, lambda tmp: fig.savefig(tmp, format=fmt, dpi=DPI))


def _colors(k: int, cmap: str = "viridis") -> list[Any]:
    mpl = _mpl()
    cm = mpl.colormaps[cmap]
    if k == 1:
        return [cm(0.0)]
    return [cm(v) for v in np.linspace(0.0, 0.85, k)]


# -- argument checking ------------------------------------------------------------------


def _vector(a: Any, what: str) -> np.ndarray:
    try:
        v = np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a numeric array") from None
    if v.ndim == 2 and 1 in v.shape:
        v = v.reshape(-1)
    if v.ndim != 1 or v.size == 0:
        raise InputError(f"{what} must be a non-empty 1-D array, got shape {v.shape}")
    return v


def _times(times: Any, k: int | None = None) -> np.ndarray:
    t = np.atleast_1d(np.asarray(times, dtype=np.float64))
    if t.ndim != 1:
        raise InputError(f"times must be a 1-D sequence, got shape {t.shape}")
    if k is not None and t.size != k:
        raise InputError(f"got {t.size} times for {k} temperature fields")
    return t


def _fields(temperatures: Any, n: int) -> list[np.ndarray]:
    if isinstance(temperatures, np.ndarray) and temperatures.ndim == 2:
        rows = list(temperatures)
    elif isinstance(temperatures, np.ndarray) and temperatures.ndim == 1:
        rows = [temperatures]
    else:
        rows = list(temperatures)
    out = []
    for i, r in enumerate(rows):
        v = _vector(r, f"temperature field {i}")
        if v.size != n:
            raise InputError(f"temperature field {i} has {v.size} values for {n} particles")
        out.append(v)
    if not out:
        raise InputError("no temperature fields to plot")
    return out


def _points_2d(points: Any) -> np.ndarray:
    try:
        p = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError("points must be a numeric (n, 2) array") from None
    if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 3:
        raise InputError(f"points must have shape (n, 2) with n >= 3, got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise InputError("points contain non-finite coordinates")
    return p


def _time_label(t: float) -> str:
    return f"t = {t:.4g}"


# -- 1D profiles --------------------------------------------------------------------------


def plot_profiles_1d(
    path: str | os.PathLike[str],
    x: Any,
    times: Sequence[float] | np.ndarray,
    temperatures: Sequence[Any] | np.ndarray,
    exact: Callable[[np.ndarray, float], Any] | None = None,
    *,
    title: str | None = "Temperature profiles",
    xlabel: str = "x",
    ylabel: str = "temperature T",
    steady: Callable[[np.ndarray], Any] | None = None,
) -> Path:
    """Temperature against ``x`` at several times, one coloured line per time.

    ``x`` is ``(n,)`` (or ``(n, 1)``), in any order (it is sorted for
    drawing); ``temperatures`` is a list of ``(n,)`` arrays (or a ``(k, n)``
    array) matching ``times``.  ``exact(x, t)`` -- vectorised over ``x`` --
    is drawn dashed in the same colour on a fine grid; ``steady(x)`` (an exact
    steady profile) black and dotted.  Returns the path.
    """
    xv = _vector(x, "x")
    fields = _fields(temperatures, xv.size)
    tv = _times(times, len(fields))
    order = np.argsort(xv, kind="stable")
    xs = xv[order]
    fig = _figure(6.4, 4.4)
    ax = fig.add_subplot()
    colors = _colors(len(fields))
    marker = "o" if xv.size <= 60 else None
    xfine = np.linspace(xs[0], xs[-1], max(400, 4 * xv.size))
    for i, (t, T) in enumerate(zip(tv, fields)):
        ax.plot(xs, T[order], color=colors[i], marker=marker, markersize=3, lw=1.6, label=_time_label(t))
        if exact is not None:
            ye = np.broadcast_to(np.asarray(exact(xfine, float(t)), dtype=np.float64), xfine.shape)
            ax.plot(xfine, ye, color=colors[i], ls="--", lw=1.0)
    if exact is not None:  # one legend entry for the line style, not one per time
        ax.plot([], [], color="0.3", ls="--", lw=1.0, label="exact")
    if steady is not None:
        ys = np.broadcast_to(np.asarray(steady(xfine), dtype=np.float64), xfine.shape)
        ax.plot(xfine, ys, color="black", ls=":", lw=1.4, label="steady state (exact)")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return _save(fig, path)


# -- 2D contours --------------------------------------------------------------------------


#: contour plots and animations of more particles draw an evenly spread subset of this many
#: (a Delaunay triangulation of 1e6 points took 22 s here; the VTK files keep every particle)
MAX_PLOT_POINTS = 200_000


def _thinned(p: np.ndarray, fields: list[np.ndarray]) -> tuple[np.ndarray, list[np.ndarray]]:
    if p.shape[0] <= MAX_PLOT_POINTS:
        return p, fields
    idx = spread_subset(p, MAX_PLOT_POINTS)
    return p[idx], [f[idx] for f in fields]


def _triangulation(p: np.ndarray, max_edge_factor: float | None) -> Any:
    from matplotlib.tri import Triangulation

    try:
        tri = Triangulation(p[:, 0], p[:, 1])
    except (ValueError, RuntimeError) as exc:
        raise InputError(f"cannot triangulate the particles for a contour plot: {exc}") from None
    if max_edge_factor is not None and tri.triangles.shape[0] > 0:
        corners = p[tri.triangles]  # (m, 3, 2)
        edges = np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2).max(axis=1)
        mask = edges > float(max_edge_factor) * np.median(edges)
        if not mask.all():
            tri.set_mask(mask)
    return tri


def _color_levels(fields: list[np.ndarray], nlevels: int) -> np.ndarray:
    finite = [f[np.isfinite(f)] for f in fields]
    finite = [f for f in finite if f.size]
    if not finite:
        raise InputError("no finite temperatures to plot")
    vmin = min(float(f.min()) for f in finite)
    vmax = max(float(f.max()) for f in finite)
    if not vmax > vmin:
        pad = max(abs(vmin) * 1e-3, 1e-3)
        vmin, vmax = vmin - pad, vmax + pad
    levels = np.linspace(vmin, vmax, max(int(nlevels), 2) + 1)
    # Widen the end levels a hair: contour generators can leave plateaus that
    # sit exactly on the extreme level unfilled.
    eps = (vmax - vmin) * 1e-7
    levels[0] -= eps
    levels[-1] += eps
    return levels


def _ticks() -> Any:
    from matplotlib.ticker import MaxNLocator

    return MaxNLocator(nbins=7)


def _contour(ax: Any, tri: Any, T: np.ndarray, levels: np.ndarray, cmap: str) -> Any:
    """tricontourf of ``T`` on ``tri`` hiding triangles with non-finite corners; None if empty."""
    from matplotlib.tri import Triangulation

    bad = ~np.isfinite(T)
    base_mask = tri.mask if tri.mask is not None else np.zeros(tri.triangles.shape[0], bool)
    if bad.any():
        mask = base_mask | bad[tri.triangles].any(axis=1)
        if mask.all():
            return None
        t2 = Triangulation(tri.x, tri.y, tri.triangles, mask=mask)
        T = np.where(bad, levels[0], T)
    else:
        t2 = tri
    return ax.tricontourf(t2, T, levels=levels, cmap=cmap)


def _panel_size(p: np.ndarray) -> tuple[float, float]:
    w = float(np.ptp(p[:, 0]))
    h = float(np.ptp(p[:, 1]))
    aspect = h / w if w > 0 and h > 0 else 1.0
    aspect = min(max(aspect, 0.3), 2.5)
    return 4.0, 4.0 * aspect + 0.6


def plot_contours_2d(
    path: str | os.PathLike[str],
    points: Any,
    temperatures: Sequence[Any] | np.ndarray,
    times: Sequence[float] | np.ndarray,
    title: str | None = "Temperature",
    *,
    levels: int = 20,
    ncols: int | None = None,
    cmap: str = "inferno",
    label: str = "T",
    max_edge_factor: float | None = 3.0,
) -> Path:
    """Filled contours of 2D fields, one panel per time, one shared colour scale.

    ``points`` is ``(n, 2)``; ``temperatures`` a list of ``(n,)`` arrays (or
    ``(k, n)``) matching ``times`` (note the order: temperatures, then times).
    Panels are laid out ``ncols`` wide (default ``min(k, 3)``) with equal
    aspect and a common colorbar.  The particles are Delaunay-triangulated;
    triangles with an edge longer than ``max_edge_factor`` times the median
    are hidden so concave domains (L-shapes, holes) are not filled across
    (``None`` keeps the whole convex hull).  Non-finite values leave holes.
    """
    p = _points_2d(points)
    fields = _fields(temperatures, p.shape[0])
    p, fields = _thinned(p, fields)
    tv = _times(times, len(fields))
    k = len(fields)
    nc = int(ncols) if ncols else min(k, 3)
    if nc < 1:
        raise InputError(f"ncols must be >= 1, got {ncols}")
    nr = math.ceil(k / nc)
    lv = _color_levels(fields, levels)
    tri = _triangulation(p, max_edge_factor)
    pw, ph = _panel_size(p)
    fig = _figure(pw * nc + 1.2, ph * nr + (0.4 if title else 0.0))
    axes = fig.subplots(nr, nc, squeeze=False)
    used = []
    mappable = None
    for i in range(nr * nc):
        ax = axes[i // nc][i % nc]
        if i >= k:
            ax.set_visible(False)
            continue
        used.append(ax)
        cs = _contour(ax, tri, fields[i], lv, cmap)
        if cs is None:
            ax.text(0.5, 0.5, "no finite data", transform=ax.transAxes, ha="center", va="center")
        elif mappable is None:
            mappable = cs
        ax.set_xlim(p[:, 0].min(), p[:, 0].max())
        ax.set_ylim(p[:, 1].min(), p[:, 1].max())
        ax.set_aspect("equal")
        ax.set_title(_time_label(tv[i]))
        ax.set_xlabel("x")
        ax.set_ylabel("y")
    if mappable is not None:
        fig.colorbar(mappable, ax=used, label=label, ticks=_ticks())
    if title:
        fig.suptitle(title)
    return _save(fig, path)


# -- probes ----------------------------------------------------------------------------------


def plot_probes(
    path: str | os.PathLike[str],
    times: Any,
    probes: Mapping[str, Any],
    *,
    title: str | None = "Probe temperatures",
    xlabel: str = "time t",
    ylabel: str = "temperature T",
    exact: Mapping[str, tuple[Any, Any]] | None = None,
    references: Mapping[str, tuple[str, Any, Any]] | None = None,
    output_times: Sequence[float] | None = None,
) -> Path:
    """Time histories: one line per probe (``probes`` maps name -> values at ``times``).

    ``exact`` maps a probe to ``(times, values)`` of the exact solution (drawn dashed in the
    probe's colour), ``references`` to ``(label, times, values)`` (published values, drawn as
    crosses); ``output_times`` get a marker on each line.  The legend has one entry per probe
    (its colour) and one per line style.
    """
    tv = _vector(times, "times")
    if not probes:
        raise InputError("no probes to plot")
    fig = _figure(6.4, 4.4)
    ax = fig.add_subplot()
    colors = _colors(len(probes), "tab10" if len(probes) <= 10 else "viridis")
    styles: dict[str, dict] = {}
    for i, (name, vals) in enumerate(probes.items()):
        v = _vector(vals, f"probe {name!r}")
        if v.size != tv.size:
            raise InputError(f"probe {name!r} has {v.size} values for {tv.size} times")
        ax.plot(tv, v, color=colors[i], lw=1.5, label=str(name))
        if output_times is not None and len(output_times) and tv.size:
            idx = np.unique(np.clip(np.searchsorted(tv, np.asarray(output_times, dtype=float)), 0, tv.size - 1))
            ax.plot(tv[idx], v[idx], ls="none", marker="o", markersize=4, color=colors[i])
            styles["fossph at output times"] = dict(ls="none", marker="o", markersize=4)
        if exact and name in exact:
            te, ve = exact[name]
            ax.plot(_vector(te, "exact times"), _vector(ve, "exact values"), color=colors[i], ls="--", lw=1.0)
            styles["exact"] = dict(ls="--", lw=1.0)
        if references and name in references:
            label, tr, vr = references[name]
            ax.plot(_vector(tr, "reference times"), _vector(vr, "reference values"), ls="none", marker="x",
                    markersize=7, mew=1.5, color=colors[i])
            styles[str(label)] = dict(ls="none", marker="x", markersize=7, mew=1.5)
    for label, style in styles.items():  # style entries drawn in grey: the colour is the probe's
        ax.plot([], [], color="0.3", label=label, **style)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return _save(fig, path)


# -- convergence ------------------------------------------------------------------------------


def fit_order(sizes: Any, errors: Any) -> float:
    """Least-squares slope of ``log(error)`` against ``log(size)``.

    Only points with positive finite size and error are used; ``nan`` when
    fewer than two distinct sizes remain.
    """
    h = np.asarray(sizes, dtype=np.float64).reshape(-1)
    e = np.asarray(errors, dtype=np.float64).reshape(-1)
    if h.size != e.size:
        raise InputError(f"got {e.size} errors for {h.size} sizes")
    ok = np.isfinite(h) & np.isfinite(e) & (h > 0) & (e > 0)
    if np.unique(h[ok]).size < 2:
        return math.nan
    slope, _ = np.polyfit(np.log(h[ok]), np.log(e[ok]), 1)
    return float(slope)


def plot_convergence(
    path: str | os.PathLike[str],
    sizes: Any,
    errors: Mapping[str, Any],
    orders: Mapping[str, float] | Sequence[float] | None = None,
    *,
    title: str | None = "Convergence",
    xlabel: str = "particle spacing h",
    ylabel: str = "error",
) -> Path:
    """Log-log error curves with their orders in the legend.

    ``errors`` maps a label (e.g. ``"L2"``) to errors at ``sizes``;
    ``orders`` gives the fitted order per label (mapping, or a sequence in the
    order of ``errors``); missing ones are fitted with :func:`fit_order`.
    Each series is drawn with markers plus its dashed power-law fit.
    Non-positive or non-finite errors are left out (log scale).
    """
    h = _vector(sizes, "sizes")
    if not np.all(np.isfinite(h) & (h > 0)):
        raise InputError("convergence sizes must be positive and finite")
    if not errors:
        raise InputError("no error series to plot")
    labels = list(errors)
    if orders is None:
        given: dict[str, float] = {}
    elif isinstance(orders, Mapping):
        given = {str(k): float(v) for k, v in orders.items()}
    else:
        ol = list(orders)
        if len(ol) != len(labels):
            raise InputError(f"got {len(ol)} orders for {len(labels)} error series")
        given = {str(lab): float(o) for lab, o in zip(labels, ol)}
    fig = _figure(6.4, 4.6)
    ax = fig.add_subplot()
    colors = _colors(len(labels), "tab10" if len(labels) <= 10 else "viridis")
    markers = "osD^vP*X"
    plotted = False
    for i, lab in enumerate(labels):
        e = _vector(errors[lab], f"errors {lab!r}")
        if e.size != h.size:
            raise InputError(f"errors {lab!r} has {e.size} values for {h.size} sizes")
        ok = np.isfinite(e) & (e > 0)
        if not ok.any():
            continue
        p = given.get(str(lab), fit_order(h, e))
        text = f"{lab} (order {p:.2f})" if math.isfinite(p) else f"{lab} (order n/a)"
        ax.plot(h[ok], e[ok], color=colors[i], marker=markers[i % len(markers)], lw=1.2, label=text)
        plotted = True
        if math.isfinite(p) and ok.sum() >= 2:
            logc = float(np.mean(np.log(e[ok]) - p * np.log(h[ok])))
            hh = np.array([h[ok].min(), h[ok].max()])
            ax.plot(hh, np.exp(logc) * hh**p, color=colors[i], ls="--", lw=0.9, alpha=0.8)
    if not plotted:
        raise InputError("no positive finite errors to plot on a log scale")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    return _save(fig, path)


# -- animation ----------------------------------------------------------------------------------


def _remove_contour(cs: Any) -> None:
    try:
        cs.remove()
    except (AttributeError, NotImplementedError):  # matplotlib < 3.8
        for c in getattr(cs, "collections", []):
            c.remove()


def animate_2d(
    path: str | os.PathLike[str],
    points: Any,
    times: Sequence[float] | np.ndarray,
    temperatures: Sequence[Any] | np.ndarray,
    *,
    fps: float = 4,
    title: str | None = "Temperature",
    levels: int = 20,
    cmap: str = "inferno",
    label: str = "T",
    max_edge_factor: float | None = 3.0,
) -> Path:
    """Animated GIF of 2D fields (one frame per time, fixed colour scale).

    Written with ``matplotlib.animation.PillowWriter``; raises
    :class:`FossphError` if pillow is not installed.
    """
    _mpl()
    try:
        import PIL  # noqa: F401
        from matplotlib.animation import PillowWriter
    except ImportError:
        raise FossphError("GIF animations need pillow: pip install pillow") from None
    if Path(path).suffix.lower() != ".gif":
        raise InputError(f"animation {path} must have the .gif extension")
    p = _points_2d(points)
    fields = _fields(temperatures, p.shape[0])
    p, fields = _thinned(p, fields)
    tv = _times(times, len(fields))
    if not fps > 0:
        raise InputError(f"fps must be positive, got {fps}")
    lv = _color_levels(fields, levels)
    tri = _triangulation(p, max_edge_factor)
    pw, ph = _panel_size(p)
    fig = _figure(pw + 1.2, ph + 0.3)
    ax = fig.add_subplot()
    ax.set_xlim(p[:, 0].min(), p[:, 0].max())
    ax.set_ylim(p[:, 1].min(), p[:, 1].max())
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    def frame_title(t: float) -> str:
        return (f"{title}, " if title else "") + _time_label(t)

    state: dict[str, Any] = {"cs": _contour(ax, tri, fields[0], lv, cmap), "txt": None}
    if state["cs"] is not None:
        # The first frame's contour set defines the (fixed) colour scale.
        fig.colorbar(state["cs"], ax=ax, label=label, ticks=_ticks())
    else:
        import matplotlib as mpl

        norm = mpl.colors.BoundaryNorm(lv, mpl.colormaps[cmap].N)
        fig.colorbar(mpl.cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax, label=label)
    ax.set_title(frame_title(float(tv[0])))
    fig.canvas.draw()
    fig.set_layout_engine("none")  # freeze the layout so frames do not jitter

    def write(tmp: Path) -> None:
        writer = PillowWriter(fps=fps)  # type: ignore[arg-type]  # the stub says int; a float rate works
        with writer.saving(fig, str(tmp), DPI):
            for i, (t, T) in enumerate(zip(tv, fields)):
                if i > 0:
                    if state["cs"] is not None:
                        _remove_contour(state["cs"])
                    if state["txt"] is not None:
                        state["txt"].remove()
                        state["txt"] = None
                    state["cs"] = _contour(ax, tri, T, lv, cmap)
                if state["cs"] is None and state["txt"] is None:
                    state["txt"] = ax.text(
                        0.5, 0.5, "no finite data", transform=ax.transAxes, ha="center", va="center"
                    )
                ax.set_title(frame_title(float(t)))
                writer.grab_frame()

    return atomic_save(path, write)
