"""The registry of particle schemes: every scheme name a model, a case file or the CLI accepts.

* gradient schemes (:data:`PAIR_VECTORS`): ``fo-ssph`` and ``sph`` (:mod:`fossph.operators.gradient`),
  the corrected ``cspm``, ``fpm`` and ``msph`` (:mod:`fossph.operators.corrected`); a model with one
  of these takes the paper's two-pass form ``q = -k grad T``, ``dT/dt = -div q / (rho c_p)``;
* direct-Laplacian schemes (:data:`CONDUCTION_SCHEMES`, :mod:`fossph.operators.laplacian`): ``msph``
  and ``brookshaw`` replace ``div(k grad T)`` as a whole;
* ``positive`` (:mod:`fossph.operators.positive`): direct positive (M-matrix) stencils;
* ``fourth-order`` (:mod:`fossph.operators.fourth`): compact Mehrstellen stencils with a mass
  operator on uniform lattices, RBF-FD stencils of degree 4 elsewhere.

``msph`` names both the MSPH gradient (as a gradient scheme) and the MSPH Laplacian (as a model
scheme): a :class:`fossph.HeatModel` with ``scheme="msph"`` uses the Laplacian.

A new scheme is one function or class in its module and one entry here.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..kernels import Kernel, get_kernel
from ..neighbors import Pairs
from ..particles import Particles
from .corrected import cspm_pair_vectors, fpm_pair_vectors, msph_pair_vectors
from .laplacian import BrookshawConduction, MSPHConduction

#: gradient schemes: name -> pair-vector function ``(particles, pairs, kernel) -> g (m, dim)``
#: (``fo-ssph`` and ``sph`` are built in :func:`pair_vectors`)
PAIR_VECTORS = {
    "fo-ssph": None,
    "sph": None,
    "cspm": cspm_pair_vectors,
    "fpm": fpm_pair_vectors,
    "msph": msph_pair_vectors,
}
SCHEMES = tuple(PAIR_VECTORS)

#: direct-Laplacian schemes: name -> :class:`fossph.operators.laplacian.Conduction` subclass. A model with one
#: of these uses it for ``div(k grad T)`` and FO-SSPH for its gradient (interpolation, flux output).
CONDUCTION_SCHEMES = {c.name: c for c in (MSPHConduction, BrookshawConduction)}
#: the positive-stencil scheme (:mod:`fossph.operators.positive`): a direct conduction operator with every
#: wall type, built from the particles, the wall conditions and the conductivity
POSITIVE = "positive"
#: the fourth-order scheme (:mod:`fossph.operators.fourth`): Mehrstellen stencils with a mass operator
#: on uniform lattices, RBF-FD stencils elsewhere
FOURTH = "fourth-order"
MODEL_SCHEMES = tuple(dict.fromkeys(SCHEMES + tuple(CONDUCTION_SCHEMES) + (POSITIVE, FOURTH)))

#: fewest neighbours a particle needs, per scheme, as a function of the dimension
MIN_NEIGHBOURS = {"fo-ssph": lambda d: d, "sph": lambda d: 1, "cspm": lambda d: d, "fpm": lambda d: d,
                   "msph": lambda d: d + d * (d + 1) // 2}


def model_gradient_scheme(scheme: str) -> str:
    """The gradient scheme a :class:`fossph.HeatModel` with ``scheme`` assembles (its own, or
    FO-SSPH for a direct-Laplacian scheme)."""
    if scheme in CONDUCTION_SCHEMES or scheme in (POSITIVE, FOURTH):
        return "fo-ssph"
    if scheme not in SCHEMES:
        raise InputError(f"scheme: unknown scheme {scheme!r}; choose one of {', '.join(MODEL_SCHEMES)}")
    return scheme


def conduction_operator(particles: Particles, scheme: str, kernel: str | Kernel, pairs: Pairs,
                        free: np.ndarray | None = None, has_flux: bool = False):
    """The direct conduction operator of a direct-Laplacian ``scheme``; None for a gradient scheme.

    ``free`` (bool (n,)) marks the particles whose rate is computed (non-Dirichlet);
    ``has_flux`` True (flux-type walls present) raises :class:`InputError` for these schemes.
    """
    cls = CONDUCTION_SCHEMES.get(scheme)
    if cls is None:
        return None
    return cls(particles, pairs, get_kernel(kernel, particles.dim), free, has_flux)


# -- the scheme registry (fossph.operators.protocol) ----------------------------------------------
from .protocol import SchemeSpec  # noqa: E402

_REGISTRY: dict[str, SchemeSpec] = {}


def register_scheme(spec: SchemeSpec) -> None:
    """Add a scheme (its :class:`~fossph.operators.protocol.SchemeSpec`) under ``spec.name``; a
    name already registered is refused."""
    if spec.name in _REGISTRY:
        raise InputError(f"scheme: {spec.name!r} is registered already")
    _REGISTRY[spec.name] = spec


def get_scheme(name: str) -> SchemeSpec:
    """The registry entry of scheme ``name``; one-line InputError naming ``scheme`` otherwise."""
    spec = _REGISTRY.get(name)
    if spec is None:
        raise InputError(f"scheme: unknown scheme {name!r}; choose one of {', '.join(_REGISTRY)}")
    return spec


def scheme_names() -> tuple[str, ...]:
    """Every registered scheme name, in registration order."""
    return tuple(_REGISTRY)
