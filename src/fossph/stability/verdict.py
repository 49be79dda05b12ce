"""The verdict on a growing mode: what it does to the answer over a run (:func:`growth_verdict`,
:class:`GrowthVerdict`, judged against :data:`GROWTH_LIMIT`), from the decay of the answer
(:func:`answer_decay`), and the refusal of a run it would spoil (:func:`growing_mode_error`).
The rule is docs/method.md's, "Growing modes"; the mode's rate comes from the screen,
:class:`fossph.stability.GrowthCheck`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..errors import NumericalError

#: a growing mode may gain at most this factor on the answer over a run (else the run is refused)
GROWTH_LIMIT = 100.0


@dataclass(frozen=True)
class GrowthVerdict:
    """What a growing mode does to the answer over a run (:func:`growth_verdict`)."""

    rate: float  #: the mode's growth rate g [1/s]
    answer_decay: float  #: the answer's decay rate d [1/s] (0: it keeps the scale of the data)
    log_factor: float  #: log of what the mode gains on the answer, (g + d) duration
    refused: bool  #: whether the gain exceeds the limit
    warning: str | None  #: the warning an accepted run carries (None when refused)


def growth_verdict(rate: float | None, duration: float, model, T: np.ndarray,
                   limit: float = GROWTH_LIMIT) -> GrowthVerdict | None:
    """How a mode growing at ``rate`` compares with the answer of ``model`` from ``T`` over
    ``duration``; None without a growing mode (``rate`` None or <= 0).

    The rule (docs/method.md, "Growing modes"): a mode growing at rate ``g`` is judged against
    what it does to the answer, not against itself. When the data are homogeneous (zero
    boundary values and sources, no time-dependent walls) the answer decays, at least at the
    rate ``d`` of the slowest physical mode (:func:`answer_decay`), and the mode gains
    ``exp((g + d) duration)`` on it; otherwise the answer keeps the scale of the data and the mode
    gains ``exp(g duration)``. A run on which it gains more than ``limit`` is refused; one with
    any positive rate accepted carries a warning.
    """
    if rate is None or rate <= 0:
        return None
    decay = answer_decay(model, T)
    log_factor = (rate + decay) * float(duration)
    refused = log_factor > math.log(limit)
    warning = None if refused else (
        f"accepted a growing mode (eigenvalue real part +{rate:.4g} 1/s): it may gain up to "
        f"x{math.exp(min(log_factor, 700)):.3g} on the answer by the end of the run (limit x{limit:g})"
        + (f", which decays at {decay:.4g} 1/s" if decay > 0 else ""))
    return GrowthVerdict(rate, decay, log_factor, refused, warning)


def growing_mode_error(model, verdict: GrowthVerdict | None, t_end: float) -> NumericalError | None:
    """The refusal of a run of ``model`` to ``t_end`` on a refused ``verdict`` (None otherwise),
    naming the mode's rate, the answer's decay and what to change for the model's scheme."""
    if verdict is None or not verdict.refused:
        return None
    g, decay, factor = verdict.rate, verdict.answer_decay, verdict.log_factor
    against = (f"relative to the answer, which decays at {decay:.4g} 1/s, it would grow by exp({factor:.3g})"
               if decay > 0 else f"it would grow by exp({factor:.3g})")
    advice = getattr(getattr(model, "spec", None), "advice", None)
    if advice is not None:  # the scheme's own (its registry entry)
        return NumericalError(
            f"the discretised operator has a growing mode (eigenvalue real part +{g:.4g} 1/s): {against} "
            f"until t = {t_end:.6g}. {advice}")
    return NumericalError(
        f"the discretised operator has a growing mode (eigenvalue real part +{g:.4g} 1/s): {against} "
        f"until t = {t_end:.6g}. The '{model.scheme}' scheme is unstable "
        f"on this particle set: strong grading or jitter, or a wide kernel support (h/d = "
        f"{smoothing_text(model.particles)}; on lattices cubic h/d >= 1.4 has growing modes next to Dirichlet "
        f"walls); name no scheme (scheme 'auto') or use scheme 'positive' (positive stencils: no growing modes "
        f"on any particle set), a more "
        f"uniform or relaxed particle set, a smaller smoothing factor, or scheme 'msph'"
    )


def smoothing_text(particles) -> str:
    """The smoothing factor h/d of a particle set: one value, or its range ``lo-hi``."""
    r = particles.h / particles.spacing
    lo, hi = float(r.min()), float(r.max())
    return f"{lo:.3g}" if hi - lo <= 1e-9 * hi else f"{lo:.3g}-{hi:.3g}"


def answer_decay(model, T: np.ndarray) -> float:
    """Decay rate of the answer from ``T`` when the data are homogeneous (zero sources, wall data and
    Dirichlet values; 0 when the answer keeps a scale): the slowest physical mode, by the Rayleigh
    quotient ``-v.L v / v.v`` of a smooth one-signed trial field, the distance ``v`` to the nearest
    Dirichlet particle (a tent vanishing on those walls, flat towards the others; 12 / pi^2 = 1.2
    times the exact rate on an interval, 1.01 times on a ball). See docs/method.md, "Growing modes"."""
    rate = model.linear_rate
    L, c = (None, None) if rate is None else (rate.L, rate.constant)
    free = model.free
    if L is None or c is None or np.any(c[free] != 0.0) or np.any(T[~free] != 0.0):
        return 0.0
    if not np.any(T[free] != 0.0):
        return 0.0
    pinned = ~free
    if np.any(pinned):
        x = model.particles.x
        v = np.zeros(model.n)
        v[free] = cKDTree(x[pinned]).query(x[free])[0]
    else:
        v = np.ones(model.n)
    norm = float(v @ v)
    if not norm > 0:
        return 0.0
    return max(0.0, -float(v @ (L @ v)) / norm)
