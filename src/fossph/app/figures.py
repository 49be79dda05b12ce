"""The plots of a run directory (``profiles.png``, ``contours.png``, ``slice.png``, ``probes.png``,
``animation.gif``), drawn from its files (VTK series or XDMF file, ``profiles.csv``, ``probes.csv``) by
:func:`draw_plots`: at the end of a run and by ``fossph plot DIR``. The drawing itself is
:mod:`fossph.io.plots` (matplotlib)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io import plots
from ..io.results import read_fields
from ..io.tables import read_probes
from .case import CaseFile

__all__ = ["draw_plots"]


def _pick(times: list[float], most: int) -> list[int]:
    """Indices of at most ``most`` output times, evenly spread, the last included, t = 0 left out."""
    idx = [i for i, t in enumerate(times) if t > 0] or list(range(len(times)))
    if len(idx) <= most:
        return idx
    return [idx[int(round(k))] for k in np.linspace(0, len(idx) - 1, most)]


def _label(case: CaseFile, quantity: str, symbol: str) -> str:
    unit = case.units.get(quantity) if hasattr(case, "units") else None
    return f"{symbol} [{unit}]" if unit else symbol


def _profiles_1d(outdir: Path) -> tuple[list[float], np.ndarray, list[np.ndarray]] | None:
    """``profiles.csv`` (a 1D run without VTK output): times, x and the fields."""
    path = outdir / "profiles.csv"
    if not path.is_file():
        return None
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
        times = [float(c.split("=", 1)[1]) for c in lines[0].split(",")[1:]]
        data = np.array([[float(v) for v in line.split(",")] for line in lines[1:] if line.strip()])
    except (OSError, ValueError, IndexError) as err:
        raise InputError(f"cannot read {path}: {err}") from None
    if data.ndim != 2 or data.shape[1] != len(times) + 1:
        raise InputError(f"cannot read {path}: malformed table")
    return times, data[:, 0], [data[:, j + 1] for j in range(len(times))]


def draw_plots(outdir: Path, case: CaseFile) -> list[str]:
    """Redraw the PNG plots (and the GIF if ``output.animation``) of a run from its files."""
    written: list[Path] = []
    title = f"{case.name}: temperature"
    T_label = _label(case, "temperature", "temperature T")
    x_label = _label(case, "length", "x")
    series = read_fields(outdir)
    if series:
        times = [t for t, _ in series]
        x = np.asarray(series[0][1].points)[:, :case.dim]
        fields = [np.asarray(m.point_data["temperature"], dtype=float) for _, m in series]
    elif case.dim == 1 and (profiles := _profiles_1d(outdir)) is not None:
        times, x1, fields = profiles
        x = x1[:, None]
    else:
        times, x, fields = [], None, []
    if fields and x is not None:
        ex = case.exact
        if case.dim == 1:
            sel = _pick(times, 8)
            exact = None if ex is None or ex.steady else (lambda xf, t: ex(xf[:, None], t))
            steady = (lambda xf: ex(xf[:, None], 0.0)) if ex is not None and ex.steady else None
            written.append(plots.plot_profiles_1d(outdir / "profiles.png", x[:, 0], [times[i] for i in sel],
                                                  [fields[i] for i in sel], exact=exact, title=title,
                                                  xlabel=x_label, ylabel=T_label, steady=steady))
        elif case.dim == 2:
            sel = _pick(times, 6)
            written.append(plots.plot_contours_2d(outdir / "contours.png", x, [fields[i] for i in sel],
                                                  [times[i] for i in sel], title=title, label=T_label))
            if case.output.animation:
                frames = sorted({0, *_pick(times, 199)})  # the initial state and at most 199 more
                written.append(plots.animate_2d(outdir / "animation.gif", x, [times[i] for i in frames],
                                                [fields[i] for i in frames], title=case.name))
        else:
            z = x[:, 2]
            mid = 0.5 * (case.lower[2] + case.upper[2])
            layer = z[np.argmin(np.abs(z - mid))]
            step = (case.upper[2] - case.lower[2]) / (case.n[2] - 1)
            mask = np.abs(z - layer) <= 0.25 * step
            if mask.sum() >= 3:
                sel = _pick(times, 6)
                written.append(plots.plot_contours_2d(outdir / "slice.png", x[mask, :2],
                                                      [fields[i][mask] for i in sel], [times[i] for i in sel],
                                                      title=f"{title}, slice z = {layer:.4g}", label=T_label))
    if (outdir / "probes.csv").is_file():
        t, values = read_probes(outdir / "probes.csv")
        if t.size >= 2 and values:
            probe_exact = None
            if case.exact is not None:
                te = t[np.unique(np.linspace(0, t.size - 1, min(t.size, 400)).astype(int))]
                probe_exact = {k: (te, np.array([case.exact(np.array([case.probes[k]]), tt)[0] for tt in te]))
                         for k in values if k in case.probes}
            refs = {k: (r.label, r.times, r.values) for k, r in case.references.items() if k in values}
            written.append(plots.plot_probes(outdir / "probes.png", t, values, title=f"{case.name}: probes",
                                             xlabel=_label(case, "time", "time t"), ylabel=T_label,
                                             exact=probe_exact, references=refs,
                                             output_times=[0.0, *case.times]))
    return [p.name for p in written]
