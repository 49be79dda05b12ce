r"""Several materials in the fourth-order scheme (:mod:`fossph.operators.fourth`): sharp interfaces.

With a :class:`fossph.materials.MaterialConductivity` every particle belongs to one material, the
shared particles of a perfect-contact interface to both sides. The operator is built side by side:

* material ``m`` (constant ``K_m = k_m Khat_m``) gets degree-4 RBF-FD / GFD rows
  (:class:`fossph.operators.rbffd.RBFFDLaplacian`) built from its own particles and its interfaces'
  only (one-sided at the interface), with the interface as a Hermite (conormal-derivative) column,
  ``g = n_m . K_m grad T = -(q . n_m)``, ``n_m`` the normal out of material m, exactly like a flux
  wall's; on a uniform lattice the rows whose compact 3^dim block lies in one material and off the
  interfaces keep Collatz's Mehrstellen stencils (:mod:`fossph.operators.mehrstellen`) with their
  mass operator, every other row has ``M`` = identity.
* A shared interface particle has one such row per side: ``C_a dT/dt - s = L_a T + w_a g_a`` and
  ``C_b dT/dt - s = L_b T + w_b g_b``; the flux balance ``g_a + g_b = 0`` (the normal flux
  continuous) eliminates the unknown flux: the row is ``theta_a L_a + theta_b L_b`` with
  ``theta_s = (1 / w_s) / (1 / w_a + 1 / w_b)``, and its capacity ``theta_a C_a + theta_b C_b``
  (:meth:`MaterialRows.capacity`, the protocol's capacity hook).
* A twinned interface (imperfect contact, :func:`fossph.materials.split_interface`) is a flux wall
  of each side: the copy on side a has ``q . n = h_c (T_a - T_b)``, the one on side b the opposite.

Each row is exact for polynomials of degree 4 on its own side, so interfaces along lattice lines or
planes keep the scheme's order (measured >= 3 with conductivity ratios 10 and 1e3,
tests/operators/test_fourth_materials.py; docs/method.md, materials and interfaces). Refused in one
line, with scheme ``positive`` suggested: materials that meet between particles (no interface
particles to carry the flux balance), a particle on two interfaces, a one-sided stencil whose
interface weight is not positive. With k(T) each side's rows act on its own Kirchhoff variable
``Phi_m(T) = int k_m``: ``Khat_m n . grad Phi_m = n . K_m(T) grad T`` is the physical flux, so the
flux balance and ``theta`` (which depend on the geometry only) are unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from ..boundary import BoundarySet
from ..errors import InputError
from ..particles import Particles
from . import mehrstellen
from .positive import conductivity_shape
from .rbffd import RBFFDLaplacian

#: a particle of one material closer than this (in its spacings) to one of another, neither on an
#: interface: the materials meet between particles (on a lattice the nearest across a resolved
#: interface is two spacings away, one across an unresolved one)
MEET = 1.5
ADVICE = "use scheme 'positive'"


def _at(particles: Particles, i: int) -> str:
    return f"particle {i} at (" + ", ".join(f"{c:.6g}" for c in particles.x[i]) + ")"


@dataclass
class MaterialRows:
    """The assembled rows of several materials (see the module docstring).

    ``L`` (n, n) the conduction operator for the materials' own conductivities (contact
    conductances included; for k(T) its pattern only), ``mass`` (n, n), ``compact`` (n,) the Mehrstellen rows, ``wall_rows`` /
    ``wall_w`` the flux-wall column, ``shared`` the rows that combine two sides with ``theta`` (s, 2)
    of the materials ``sides`` (s, 2), ``side_capacity`` the materials' ``rho c_p`` per particle."""

    L: sp.csr_matrix
    mass: sp.csr_matrix
    compact: np.ndarray
    wall_rows: np.ndarray
    wall_w: np.ndarray
    shared: np.ndarray
    theta: np.ndarray
    sides: np.ndarray
    side_capacity: list = field(default_factory=list)
    stats: dict = field(default_factory=dict)
    #: per material, its rows for unit ``k_ref`` (on ``Phi_m``), weighted (``theta`` on shared rows)
    unit: list = field(default_factory=list)
    #: the contact conductances' part of ``L`` (on T)
    contact: sp.csr_matrix | None = None
    #: (n,) the material of each particle (side a on shared interface particles)
    material_id: np.ndarray | None = None

    def capacity(self, C: np.ndarray) -> np.ndarray:
        """``C`` with each combined interface row's capacity ``theta_a C_a + theta_b C_b``."""
        out = np.array(C, dtype=float, copy=True)
        if self.shared.size and self.side_capacity:
            ca = np.array([self.side_capacity[a][i] for a, i in zip(self.sides[:, 0], self.shared)])
            cb = np.array([self.side_capacity[b][i] for b, i in zip(self.sides[:, 1], self.shared)])
            out[self.shared] = self.theta[:, 0] * ca + self.theta[:, 1] * cb
        return out

    def source(self, values) -> np.ndarray:
        """(n,) the source per row from one per material (``values[m]``: a number or (n,)): each
        particle its material's, a shared interface row ``theta_a s_a + theta_b s_b`` (a row there is
        both sides' equations combined; the source of one side alone there costs an O(h) error)."""
        assert self.material_id is not None
        n = self.material_id.size
        per = np.stack([np.broadcast_to(np.asarray(v, dtype=float), (n,)) for v in values])
        if per.shape[0] != len(self.unit):
            raise InputError(f"source: give one value per material ({len(self.unit)}), got {per.shape[0]}")
        out = per[self.material_id, np.arange(n)]
        if self.shared.size:
            va = np.array([per[a][i] for a, i in zip(self.sides[:, 0], self.shared)])
            vb = np.array([per[b][i] for b, i in zip(self.sides[:, 1], self.shared)])
            out[self.shared] = self.theta[:, 0] * va + self.theta[:, 1] * vb
        return out


def _faces(conductivity, n: int):
    """The interfaces between different materials (InterfaceData), refusing what the rows cannot
    carry: a twinned interface inside one material, a particle on two interfaces."""
    faces, count = [], np.zeros(n, dtype=np.int64)
    for f in getattr(conductivity, "interfaces", ()):
        if f.a == f.b and f.face.twin is None:
            continue  # two regions of one material: no interface to the scheme
        if f.a == f.b:
            raise InputError(f"interfaces.{f.name}: scheme 'fourth-order' needs different materials either side "
                             f"of a contact; {ADVICE}")
        faces.append(f)
        count[f.face.particles()] += 1
    if np.any(count > 1):
        i = int(np.argmax(count > 1))
        raise InputError(f"interfaces: scheme 'fourth-order' has no rows for particle {i} on two interfaces; {ADVICE}")
    return faces, count > 0


def _check_meeting(particles: Particles, material_id: np.ndarray, on_face: np.ndarray, count: int) -> None:
    """Refuse materials that meet between particles: a particle off the interfaces within ``MEET``
    spacings of one of another material off them, with no interface particle within 3/4 of a spacing of
    the pair's midpoint (a curved interface between generated particles has its particles there)."""
    x, s = particles.x, particles.spacing
    for m in range(count):
        mine = np.flatnonzero((material_id == m) & ~on_face)
        other = np.flatnonzero((material_id != m) & ~on_face)
        if not mine.size or not other.size:
            continue
        d, j = cKDTree(x[other]).query(x[mine])
        close = d < MEET * np.minimum(s[mine], s[other[j]])
        if np.any(close) and on_face.any():  # an interface between them: its particles near the pair's midpoint
            face = np.flatnonzero(on_face)
            mid = 0.5 * (x[mine] + x[other[j]])
            gap, _ = cKDTree(x[face]).query(mid)
            close &= gap > 0.75 * s[mine]
        if np.any(close):
            i = int(mine[np.argmax(close)])
            raise InputError(f"materials: scheme 'fourth-order' needs interface particles where materials meet; "
                             f"{_at(particles, i)} and its neighbour across are of different materials with none "
                             f"between (regions along lattice lines: fossph.materials.regions_from_boxes); {ADVICE}")


def refusal(particles: Particles, conductivity) -> str | None:
    """Why the fourth-order rows refuse these materials (the one-line message), or None: what
    ``scheme="auto"`` asks before choosing them (:mod:`fossph.operators.auto`)."""
    try:
        for name, part in zip(conductivity.names, conductivity.parts):
            if conductivity_shape(part, particles.dim) is None:
                return f"materials.{name}.k: per-axis conductivities of different temperature dependence"
        _, on_face = _faces(conductivity, particles.n)
        _check_meeting(particles, conductivity.material_id, on_face, len(conductivity.parts))
    except InputError as err:
        return str(err)
    return None


def _compact_rows(x: np.ndarray, lattice, free: np.ndarray, owner: np.ndarray) -> np.ndarray:
    """(n,) the material whose Mehrstellen rows they are (-1: none): free lattice particles whose
    3^dim block lies inside the lattice and in one material off its interfaces (``owner``: the
    material of each particle off the interfaces, -1 on them)."""
    shape, _, index = lattice
    n, dim = x.shape
    out = np.full(n, -1, dtype=np.int64)
    rows = np.flatnonzero(free & mehrstellen.interior_rows(shape, index))
    if not rows.size:
        return out
    order = np.empty(int(np.prod(shape)), dtype=np.int64)
    order[np.ravel_multi_index(index.T, shape)] = np.arange(n)
    strides = np.cumprod((1,) + tuple(shape[:0:-1]))[::-1]
    offsets = np.array(np.meshgrid(*[[-1, 0, 1]] * dim, indexing="ij")).reshape(dim, -1).T
    block = owner[order[np.ravel_multi_index(index[rows].T, shape)[:, None] + (offsets @ strides)[None, :]]]
    one = np.all(block == block[:, :1], axis=1) & (block[:, 0] >= 0)
    out[rows[one]] = block[one, 0]
    return out


def assemble(particles: Particles, boundaries: BoundarySet, conductivity, free: np.ndarray, stencil: str,
             rbf: dict | None) -> MaterialRows:
    """The rows of the fourth-order operator for several materials (see the module docstring)."""
    n, dim = particles.n, particles.dim
    parts, material_id = conductivity.parts, conductivity.material_id
    names = conductivity.names
    khat = []
    for name, part in zip(names, parts):
        shape = conductivity_shape(part, dim)
        if shape is None:
            raise InputError(f"materials.{name}.k: scheme 'fourth-order' needs per-axis conductivities of one "
                             f"temperature dependence, k_a(T) = c_a k(T) (the Kirchhoff transform); {ADVICE}")
        khat.append(np.diag(shape).copy())
    # the operators per material for unit k_ref (k_ref = k along the first axis), weighted per row
    unit = [sp.csr_matrix((n, n)) for _ in parts]
    faces, on_face = _faces(conductivity, n)
    _check_meeting(particles, material_id, on_face, len(parts))
    members = [material_id == m for m in range(len(parts))]
    for f in faces:
        if f.face.twin is None:
            members[f.b][f.face.index] = True
    lattice = mehrstellen.lattice_index(particles.x) if stencil != "rbf-fd" else None
    if stencil == "mehrstellen" and lattice is None:
        raise InputError("fourth-order stencil 'mehrstellen' needs a uniform tensor lattice of particles; "
                         "use stencil 'auto' or 'rbf-fd'")
    owner = np.where(on_face, -1, material_id)
    compact_of = _compact_rows(particles.x, lattice, free, owner) if lattice is not None else np.full(n, -1)
    compact = compact_of >= 0
    # each side's rows, its interface data (normal out of the side) and weights
    mass_parts = []
    q = sum(g[1].shape[0] * g[1].shape[1] for g in boundaries.groups)
    wall_rows, wall_w = np.zeros(q, dtype=np.int64), np.zeros(q)
    shared = np.concatenate([f.face.index for f in faces if f.face.twin is None] or [np.zeros(0, dtype=np.int64)])
    shared = shared[free[shared]]
    pos = np.full(n, -1, dtype=np.int64)
    pos[shared] = np.arange(shared.size)
    w_side = np.zeros((shared.size, 2))
    sides = np.zeros((shared.size, 2), dtype=np.int64)
    built, contact = [], []
    rbf_rows, hermite = 0, 0
    stats_rbf: dict | None = None
    for m in range(len(parts)):
        if np.any(compact_of == m):
            Lm, Mm = mehrstellen.operators(particles.x, compact_of == m, khat[m], lattice)
            unit[m] = unit[m] + Lm
            mass_parts.append(Mm)
        rows = free & members[m] & ~compact
        if not rows.any():
            continue
        fidx, fnrm, ftag = [], [], []
        for t, f in enumerate(faces):
            if f.a == m:
                fidx.append(f.face.index)
                fnrm.append(f.face.normal)
                ftag.append(np.stack([np.full(f.face.index.size, t), np.zeros(f.face.index.size, int)], 1))
            elif f.b == m:
                fidx.append(f.face.index if f.face.twin is None else f.face.twin)
                fnrm.append(-f.face.normal)
                ftag.append(np.stack([np.full(f.face.index.size, t), np.ones(f.face.index.size, int)], 1))
        index = np.concatenate(fidx) if fidx else np.zeros(0, dtype=np.int64)
        normal = np.concatenate(fnrm) if fnrm else np.zeros((0, dim))
        tag = np.concatenate(ftag) if ftag else np.zeros((0, 2), dtype=np.int64)
        R = RBFFDLaplacian(particles, boundaries, khat[m], free=rows, candidates=members[m], faces=(index, normal),
                           **(rbf or {}))
        built.append((m, rows, R, index, tag))
        rbf_rows += int(np.count_nonzero(rows))
        hermite += int(R.stats["hermite_rows"])
        stats_rbf = stats_rbf or dict(R.stats)
        for (e, (t, side)), i in zip(enumerate(tag), index):
            f = faces[t]
            if not rows[i]:
                continue
            w = R.face_w[e]
            if not w > 0.0:
                raise InputError(f"interfaces.{f.name}: the one-sided fourth-order stencil of {_at(particles, int(i))} "
                                 f"({names[m]} side) has a non-positive interface weight {w:.3g}; {ADVICE}")
            if f.face.twin is None:
                w_side[pos[i], side] = w
                sides[pos[i], side] = m
            else:
                if side == 1:
                    other = f.face.index[int(np.flatnonzero(f.face.twin == i)[0])]
                else:
                    other = f.face.twin[int(np.flatnonzero(f.face.index == i)[0])]
                assert f.h_c is not None  # twinned interfaces carry a contact conductance (MaterialMap)
                contact.append((int(i), int(other), w * f.h_c))
    theta = np.zeros((shared.size, 2))
    if shared.size:
        inv = 1.0 / w_side
        theta = inv / inv.sum(axis=1, keepdims=True)
    weight = np.zeros((len(parts), n))
    for m, rows, R, _, _ in built:
        weight[m, rows] = 1.0
    for s in range(2):
        weight[sides[:, s], shared] = theta[:, s]
    for m, rows, R, _, _ in built:
        unit[m] = unit[m] + sp.diags(weight[m]) @ R.matrix()
        if q:
            wall_rows = R.wall_rows
            wall_w = wall_w + weight[m, R.wall_rows] * R.wall_w
    Lc = sp.csr_matrix((n, n))
    if contact:
        i, j, c = (np.array(v) for v in zip(*contact))
        Lc = sp.csr_matrix((np.concatenate([-c, c]), (np.concatenate([i, i]), np.concatenate([i, j]))), shape=(n, n))
    unit = [_canonical(U) for U in unit]
    Lc = _canonical(Lc)
    if all(p.is_constant for p in parts):
        kref = [float(np.ravel(np.broadcast_to(p.constant, (dim,)))[0]) for p in parts]
        L = _canonical(sum((k * U for k, U in zip(kref, unit)), Lc))
    else:  # the pattern only (the rates go material by material through the Kirchhoff variables)
        L = _canonical(sum(unit, Lc))
        L.data[:] = 1.0
    ident = np.flatnonzero(~compact)
    M = sp.csr_matrix((np.ones(ident.size), (ident, ident)), shape=(n, n))
    for Mm in mass_parts:
        M = M + Mm
    M = sp.csr_matrix(M)
    M.sort_indices()
    side_capacity = []
    materials = getattr(conductivity, "materials", None)
    if materials is not None:
        side_capacity = [np.asarray(materials.side_capacity(m), dtype=float) for m in range(len(parts))]
    stats: dict = {"lattice": lattice is not None, "mehrstellen_rows": int(np.count_nonzero(compact)),
             "rbf_rows": rbf_rows, "interface_rows": int(shared.size), "contact_rows": len(contact)}
    if stats_rbf is not None:
        stats_rbf.update(rows=rbf_rows, hermite_rows=hermite)
        stats["rbf"] = stats_rbf
    return MaterialRows(L, M, compact, wall_rows, wall_w, shared, theta, sides, side_capacity, stats, unit, Lc,
                        np.asarray(material_id, dtype=np.int64))


def _canonical(A) -> sp.csr_matrix:
    A = sp.csr_matrix(A)
    A.sum_duplicates()
    A.sort_indices()
    return A
