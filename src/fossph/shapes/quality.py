"""Particle quality report: spacing, neighbour counts, FO-SSPH moment-matrix conditioning.

:func:`quality_report` works on any :class:`fossph.Particles` (not only the ones
made here) and needs only numpy/scipy; ``fossph check`` can print
``str(report)`` or store ``report.to_dict()``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InputError
from ..kernels import Kernel, get_kernel
from ..neighbors import find_pairs
from ..operators import MIN_MOMENT_RATIO
from ..particles import Particles


@dataclass(frozen=True)
class QualityReport:
    """What :func:`quality_report` measured.

    Attributes
    ----------
    n, dim : particle count and dimension.
    min_spacing, max_spacing : smallest / largest nearest-neighbour distance [m], with the
        particle index of each (``min_spacing_at``, ``max_spacing_at``).
    spacing_ratio : ``min_spacing / d_i`` at the closest particle (1 on a lattice).
    neighbours_min, neighbours_mean, neighbours_max : neighbour counts within ``support * h_ij``.
    worst_condition : largest 2-norm condition number of the FO-SSPH moment matrix
        ``A_i = sum_j V_j (x_j - x_i)(x_j - x_i)^T W_ij`` (inf when singular), at particle
        ``worst_at`` (position ``worst_position``, ``worst_neighbours`` neighbours, on walls and
        interfaces ``worst_walls``).
    ill_conditioned : indices whose condition number exceeds ``1 / MIN_MOMENT_RATIO``, the
        limit at which :func:`fossph.gradient_operator` refuses the particles.
    few_neighbours : indices with fewer than ``min_neighbours`` neighbours.
    min_neighbours : the threshold used.
    walls : particle count per wall.
    regions, interfaces : particle count per region and per interface (a domain of several
        regions, :class:`fossph.shapes.Assembly`; empty otherwise).
    kernel, support : kernel name and support radius (units of h) used.
    """

    n: int
    dim: int
    min_spacing: float
    min_spacing_at: int
    max_spacing: float
    max_spacing_at: int
    spacing_ratio: float
    neighbours_min: int
    neighbours_mean: float
    neighbours_max: int
    worst_condition: float
    worst_at: int
    worst_position: tuple[float, ...]
    worst_neighbours: int
    worst_walls: tuple[str, ...]
    ill_conditioned: np.ndarray
    few_neighbours: np.ndarray
    min_neighbours: int
    walls: dict[str, int] = field(default_factory=dict)
    kernel: str = "cubic"
    support: float = 2.0
    regions: dict[str, int] = field(default_factory=dict)
    interfaces: dict[str, int] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """No particle is ill-conditioned or short of neighbours."""
        return self.ill_conditioned.size == 0 and self.few_neighbours.size == 0

    def to_dict(self) -> dict:
        """JSON-ready summary (index lists truncated to their first 100 entries)."""
        return {
            "n": self.n, "dim": self.dim, "min_spacing": self.min_spacing, "min_spacing_at": self.min_spacing_at,
            "max_spacing": self.max_spacing, "max_spacing_at": self.max_spacing_at,
            "spacing_ratio": self.spacing_ratio, "neighbours": {
                "min": self.neighbours_min, "mean": self.neighbours_mean, "max": self.neighbours_max},
            "worst_condition": self.worst_condition, "worst_at": self.worst_at,
            "worst_position": list(self.worst_position), "worst_neighbours": self.worst_neighbours,
            "worst_walls": list(self.worst_walls),
            "ill_conditioned": {"count": int(self.ill_conditioned.size), "first": self.ill_conditioned[:100].tolist()},
            "few_neighbours": {"count": int(self.few_neighbours.size), "threshold": self.min_neighbours,
                               "first": self.few_neighbours[:100].tolist()},
            "walls": dict(self.walls), "regions": dict(self.regions), "interfaces": dict(self.interfaces),
            "kernel": self.kernel, "support": self.support, "ok": self.ok,
        }

    def __str__(self) -> str:
        pos = ", ".join(f"{c:.6g}" for c in self.worst_position)
        on = f" on {', '.join(self.worst_walls)}" if self.worst_walls else " (interior)"
        walls = ", ".join(f"{k} {v}" for k, v in self.walls.items()) or "none"
        lines = [
            f"particles: {self.n} in {self.dim}D; walls: {walls}",
            f"nearest-neighbour spacing: min {self.min_spacing:.4g} (particle {self.min_spacing_at}, "
            f"{self.spacing_ratio:.3g} d), max {self.max_spacing:.4g} (particle {self.max_spacing_at})",
            f"neighbours within {self.support:g} h ({self.kernel} kernel): min {self.neighbours_min}, "
            f"mean {self.neighbours_mean:.1f}, max {self.neighbours_max}",
            f"worst moment-matrix condition number: {self.worst_condition:.3g} at particle {self.worst_at} "
            f"({pos}){on}, {self.worst_neighbours} neighbours",
            f"ill-conditioned (cond > {1 / MIN_MOMENT_RATIO:.0e}): {self.ill_conditioned.size}; "
            f"fewer than {self.min_neighbours} neighbours: {self.few_neighbours.size}"
            + (f" (first: {', '.join(map(str, self.few_neighbours[:10].tolist()))})" if self.few_neighbours.size else ""),
        ]
        if self.regions:
            lines.insert(1, "regions: " + ", ".join(f"{k} {v}" for k, v in self.regions.items()) + "; interfaces: "
                         + (", ".join(f"{k} {v}" for k, v in self.interfaces.items()) or "none"))
        return "\n".join(lines)


def quality_report(particles: Particles, kernel: str | Kernel = "cubic", support: float | None = None,
                   min_neighbours: int | None = None) -> QualityReport:
    """Measure a particle set for FO-SSPH.

    Parameters
    ----------
    particles : any particle set.
    kernel : kernel name or instance (its ``W`` weights the moment matrix).
    support : radius, in units of ``h_ij``, within which neighbours are counted (default: the
        kernel's own support, i.e. the neighbours the operator uses). The moment matrix
        always uses the kernel's weights.
    min_neighbours : particles with fewer neighbours are listed (default ``2 * dim + 1``:
        fewer leaves the symmetric moment matrix close to rank-deficient on a boundary).
    """
    if not isinstance(particles, Particles):
        raise InputError("quality_report needs a fossph Particles object")
    k = get_kernel(kernel, particles.dim)
    sup = k.support if support is None else float(support)
    if not (np.isfinite(sup) and sup > 0):
        raise InputError(f"support must be positive, got {support!r}")
    dim, n = particles.dim, particles.n
    thr = 2 * dim + 1 if min_neighbours is None else int(min_neighbours)
    dist, idx = cKDTree(particles.x).query(particles.x, k=2)
    nn = dist[:, 1]
    pairs = find_pairs(particles, sup)
    counts = pairs.count(n)
    # the moment matrix as the operator builds it (pairs beyond the kernel's support weigh zero)
    w = particles.volume[pairs.j] * k.W(pairs.r, pairs.h)
    A = np.empty((n, dim, dim))
    for a in range(dim):
        for b in range(a, dim):
            A[:, a, b] = A[:, b, a] = np.bincount(pairs.i, weights=w * pairs.dx[:, a] * pairs.dx[:, b], minlength=n)
    ev = np.linalg.eigvalsh(A)
    with np.errstate(divide="ignore", invalid="ignore"):
        cond = np.where(ev[:, 0] > 0, ev[:, -1] / np.where(ev[:, 0] > 0, ev[:, 0], 1.0), np.inf)
    worst = int(np.argmax(cond))
    on_walls = tuple(name for name, wall in particles.walls.items() if np.any(wall.index == worst))
    on_walls += tuple(name for name, face in particles.interfaces.items() if np.any(face.particles() == worst))
    i_min, i_max = int(np.argmin(nn)), int(np.argmax(nn))
    return QualityReport(
        n=n, dim=dim, min_spacing=float(nn[i_min]), min_spacing_at=i_min, max_spacing=float(nn[i_max]),
        max_spacing_at=i_max, spacing_ratio=float(nn[i_min] / particles.spacing[i_min]),
        neighbours_min=int(counts.min()), neighbours_mean=float(counts.mean()), neighbours_max=int(counts.max()),
        worst_condition=float(cond[worst]), worst_at=worst, worst_position=tuple(float(c) for c in particles.x[worst]),
        worst_neighbours=int(counts[worst]), worst_walls=on_walls,
        ill_conditioned=np.flatnonzero(cond > 1.0 / MIN_MOMENT_RATIO), few_neighbours=np.flatnonzero(counts < thr),
        min_neighbours=thr, walls={name: int(np.unique(w.index).size) for name, w in particles.walls.items()},
        kernel=getattr(k, "name", type(k).__name__), support=sup,
        regions={name: int(idx.size) for name, idx in particles.regions.items()},
        interfaces={name: int(face.particles().size) for name, face in particles.interfaces.items()},
    )
