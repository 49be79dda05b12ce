"""Memory and size estimates made before anything is allocated.

A case file can ask for more than the machine holds (a lattice of 5e7 particles, a smoothing
factor of 1e6 that makes every particle a neighbour of every other).  :func:`estimate` predicts
the particle count, the neighbours per particle and the peak memory of the set-up from the case
alone, and :func:`require_fits` refuses, with the estimate in the message, what will not fit in
the memory actually available (``MemAvailable``, a cgroup limit or ``FOSSPH_MEMORY_LIMIT``, e.g.
``4G``, whichever is lowest).

The model of the set-up peak per particle is ``256 B + 12 B x (L + dim m)`` (one CSR entry of
8-byte value + 4-byte index per operator entry: ``m`` neighbours per gradient row, ``L`` entries
per row of the composed rate, the lattice points within twice the support), times 2.5 without
numba (pair arrays).  Measured peaks (README, benchmarks) lie below it: 2D cubic h = 1.1 d,
1001^2: ~1.0 kB measured, 1.5 kB estimated.

Particles generated in a shapes domain (:func:`estimate_generated`) are counted from the geometry
before any is generated (:func:`fossph.shapes.count.expected_size`), their neighbours on the
lattice they are drawn on (the hexagonal lattices hold more at one spacing), and the model is
multiplied by :data:`GENERATED`: measured set-up peaks at h = d, cubic kernel, above the peak
after loading the case (FO-SSPH, numba): square lattice in the unit square 1.26 kB (3.9e5
particles; the box lattice of that size 1.27 kB), in a square with a round hole 1.51 kB (4.4e5,
1.3x), hexagonal lattice in the unit square 2.02 kB (3.7e5; the model with its 19 / 61
neighbours gives 1.44 kB, 1.4x).  Generation's own peak, ~70 B per candidate point drawn over
the bounding box (measured 33 B square, 67 B hexagonal, in a thin ring), counts where it is the
larger (a thin domain in a large box).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError

__all__ = ["Estimate", "lattice_neighbours", "available_memory", "estimate_bytes", "estimate_generated",
           "require_fits", "GENERATED", "CANDIDATE_BYTES"]

#: the set-up of generated particles over the model of a lattice's (measured 1.3-1.4x, module docstring)
GENERATED = 1.4
#: bytes of generation's peak per candidate point drawn over the bounding box (measured 33-67 B)
CANDIDATE_BYTES = 70.0


@dataclass(frozen=True)
class Estimate:
    particles: float
    neighbours: float  # per particle, itself included
    nbytes: float
    where: str = ""  # the domain in words (generated particles), e.g. "polygon of area 1 at spacing 0.01 ..."

    def text(self) -> str:
        where = f" in the {self.where}" if self.where else ""
        return (f"about {self.particles:.3g} particles{where} with ~{self.neighbours:.3g} neighbours each need "
                f"~{_size(self.nbytes)} (estimate)")


def _size(nbytes: float) -> str:
    for unit, scale in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if nbytes >= scale:
            return f"{nbytes / scale:.3g} {unit}"
    return f"{nbytes:.0f} B"


def lattice_neighbours(radius: float, dim: int) -> float:
    """Points of the unit lattice Z^dim within ``radius`` of the origin (itself included)."""
    r = float(radius)
    if r < 60 ** (3 / dim):  # count exactly (at most ~1e6 candidates)
        import numpy as np

        k = np.arange(-math.floor(r), math.floor(r) + 1, dtype=float)
        sq = k**2
        total = sq
        for _ in range(dim - 1):
            total = (total[..., None] + sq)
        return float(np.count_nonzero(total <= r * r * (1 + 1e-12)))
    return math.pi ** (dim / 2) / math.gamma(dim / 2 + 1) * r**dim


def estimate_bytes(particles: float, support_over_d: float, dim: int, compiled: bool | None = None) -> Estimate:
    """The set-up peak of ``particles`` particles whose kernel reaches ``support_over_d`` spacings."""
    n = float(particles)
    m = min(lattice_neighbours(support_over_d, dim), n)
    rate = min(lattice_neighbours(2 * support_over_d, dim), n)
    if compiled is None:
        try:
            import numba  # noqa: F401
            compiled = True
        except ImportError:
            compiled = False
    per = (256.0 + 12.0 * (rate + dim * m)) * (1.0 if compiled else 2.5)
    return Estimate(n, m, n * per)


def _numba_present() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def estimate_generated(size, support_over_d: float, compiled: bool | None = None) -> Estimate:
    """The peak of generating and setting up the particles of a shapes domain, from ``size`` (a
    :class:`fossph.shapes.count.SizeEstimate`) before any is generated; see the module docstring."""
    from ..shapes.count import lattice_neighbours as neighbours

    n = float(size.particles)
    m = min(neighbours(support_over_d, size.dim, size.lattice), n)
    rate = min(neighbours(2 * support_over_d, size.dim, size.lattice), n)
    compiled = _numba_present() if compiled is None else compiled
    per = GENERATED * (256.0 + 12.0 * (rate + size.dim * m)) * (1.0 if compiled else 2.5)
    return Estimate(n, m, max(n * per, CANDIDATE_BYTES * float(size.candidates)), size.text)


def available_memory() -> float | None:
    """Bytes of memory this process can still use (None when unknown)."""
    avail = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                avail = float(line.split()[1]) * 1024
                break
    except (OSError, ValueError, IndexError):
        pass
    if avail is None:
        try:
            avail = float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
        except (ValueError, OSError, AttributeError):
            avail = None
    for limit_file, usage_file in (("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
                                   ("/sys/fs/cgroup/memory/memory.limit_in_bytes",
                                    "/sys/fs/cgroup/memory/memory.usage_in_bytes")):
        try:
            limit = Path(limit_file).read_text().strip()
            if limit.isdigit() and int(limit) < 2**60:
                free = float(int(limit) - int(Path(usage_file).read_text().strip()))
                avail = free if avail is None else min(avail, free)
            break
        except (OSError, ValueError):
            continue
    limit = os.environ.get("FOSSPH_MEMORY_LIMIT", "").strip()
    if limit:
        scale = {"k": 2**10, "m": 2**20, "g": 2**30, "t": 2**40}.get(limit[-1].lower(), 1)
        try:
            value = float(limit[:-1] if scale != 1 else limit) * scale
        except ValueError:
            raise InputError(f"FOSSPH_MEMORY_LIMIT: expected bytes or a size such as 4G, got {limit!r}") from None
        avail = value if avail is None else min(avail, value)
    return avail


#: the share of the available memory a set-up may be estimated to need
MEMORY_SHARE = 0.8


def require_fits(est: Estimate, field: str, available: float | None = None) -> None:
    """Raise :class:`~fossph.errors.InputError` naming ``field`` when ``est`` exceeds the memory available."""
    avail = available_memory() if available is None else available
    if avail is not None and est.nbytes > MEMORY_SHARE * avail:
        raise InputError(f"{field}: {est.text()}, more than {MEMORY_SHARE:.0%} of the {_size(avail)} of memory "
                         "available (FOSSPH_MEMORY_LIMIT lowers it); "
                         "use fewer particles or a smaller smoothing factor")
