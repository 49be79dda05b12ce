"""Several materials on one particle set: their regions, the interfaces between them and the
per-particle conductivity and heat capacity the schemes see.

A :class:`Materials` names materials (:class:`fossph.Material`: k, rho, c_p each) and the region
each occupies: a region of the particle set (:attr:`fossph.Particles.regions`, e.g. a named polygon
of a :mod:`fossph.shapes` domain), a box ``(lo, hi)``, a function ``inside(x) -> bool``, particle
indices or a mask, or ``"rest"`` (every particle no other material claims). Resolved on a particle
set (:meth:`Materials.resolve`) it gives a :class:`MaterialMap`: the material of every particle,
the heat capacity per particle and a :class:`MaterialConductivity` (``k_a(T)`` per particle), and
the interfaces of the particle set (:class:`fossph.particles.Interface`) with the materials either
side and their contact conductance ``h_c`` [W/(m^2 K)] (None: perfect contact).

Where two materials meet, the schemes either resolve the interface sharply (its particles carry the
flux balance: positive stencils) or smear it with the harmonic-mean pair conductivity of Cleary and
Monaghan; the scheme's :class:`fossph.operators.protocol.Capabilities` say which (docs/method.md,
materials and interfaces).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from .errors import InputError, NumericalError
from .material import Conductivity, Material
from .particles import Interface, Particles

__all__ = ["REST", "Materials", "MaterialMap", "MaterialConductivity", "InterfaceData", "regions_from_boxes",
           "split_interface", "harmonic_mean"]

#: the region of every particle no other material claims
REST = "rest"

Region = str | tuple | np.ndarray | Callable


@dataclass(frozen=True)
class InterfaceData:
    """One interface of a resolved :class:`MaterialMap`: its particles (:class:`Interface`), the
    materials either side (indices into :attr:`MaterialMap.names`, ``a`` where the normal starts)
    and the contact conductance ``h_c`` (None: perfect contact, T and the normal flux continuous)."""

    name: str
    face: Interface
    a: int
    b: int
    h_c: float | None


def harmonic_mean(ki: np.ndarray, kj: np.ndarray) -> np.ndarray:
    """The pair conductivity ``2 k_i k_j / (k_i + k_j)`` (Cleary & Monaghan, J. Comput. Phys. 148, 1999)."""
    return 2.0 * ki * kj / (ki + kj)


class MaterialConductivity:
    """Per-axis conductivity ``k_a(T)`` of several materials, one per particle.

    It reads like :class:`fossph.material.Conductivity`: :meth:`values` (n, dim) at the particle
    temperatures, :attr:`is_constant`, :attr:`constant` ((n, dim) per particle when no material's
    k depends on T), :meth:`maximum` ((n, dim), each particle its own material's largest k over a
    temperature range). :attr:`parts` are the materials' conductivities, :attr:`material_id` (n,)
    the material of each particle, :attr:`members` the particles of each material.
    """

    def __init__(self, parts: list[Conductivity], material_id: np.ndarray, names: list[str]):
        self.parts = parts
        self.material_id = np.asarray(material_id, dtype=np.int64)
        self.names = list(names)
        self.n = self.material_id.size
        self.dim = len(parts[0].funcs)
        self.members = [np.flatnonzero(self.material_id == m) for m in range(len(parts))]
        self.description = "; ".join(f"{nm}: {p.description}" for nm, p in zip(names, parts))
        #: the resolved interfaces (:class:`InterfaceData`) and the :class:`MaterialMap` (set by it)
        self.interfaces: list[InterfaceData] = []
        self.materials: MaterialMap | None = None
        self.constant: np.ndarray | None = None
        if all(p.is_constant for p in parts):
            const = np.empty((self.n, self.dim))
            for p, idx in zip(parts, self.members):
                const[idx] = np.broadcast_to(np.asarray(p.constant, dtype=float), (self.dim,))
            const.setflags(write=False)
            self.constant = const

    @property
    def is_constant(self) -> bool:
        """True when no material's k depends on T."""
        return self.constant is not None

    def for_dim(self, dim: int) -> "MaterialConductivity":
        if dim != self.dim:
            raise InputError(f"materials have {self.dim} conductivity axes but the problem has dim={dim}")
        return self

    def values(self, T: np.ndarray) -> np.ndarray:
        """(n, dim) conductivity at the particle temperatures T (n,); raises where one is not positive."""
        if self.constant is not None:
            return self.constant
        T = np.asarray(T, dtype=float)
        k = np.empty((T.shape[0], self.dim))
        for p, idx in zip(self.parts, self.members):
            try:
                k[idx] = p.values(T[idx])
            except NumericalError as err:
                m = self.names[self.parts.index(p)]
                raise NumericalError(f"material {m!r}: {err}") from None
        return k

    def maximum(self, t_low: float, t_high: float, samples: int = 201) -> np.ndarray:
        """(n, dim): at each particle the largest k_a of its material on [t_low, t_high] (sampled)."""
        out = np.empty((self.n, self.dim))
        for p, idx in zip(self.parts, self.members):
            out[idx] = p.maximum(t_low, t_high, samples) if not p.is_constant else np.broadcast_to(
                np.asarray(p.constant, dtype=float), (self.dim,))
        return out


class MaterialMap:
    """A :class:`Materials` resolved on a particle set (see the module docstring)."""

    def __init__(self, particles: Particles, names: list[str], parts: list[Material], material_id: np.ndarray,
                 interfaces: list[InterfaceData]):
        self.particles = particles
        self.names = names
        self.parts = parts
        self.material_id = material_id
        self.interfaces = interfaces
        dim = particles.dim
        self.conductivity = MaterialConductivity([p.k.for_dim(dim) for p in parts], material_id, names)
        #: the interfaces, also on the conductivity the schemes get (their factories see that only)
        self.conductivity.interfaces = interfaces
        self.conductivity.materials = self

    @property
    def count(self) -> int:
        """How many materials."""
        return len(self.names)

    def side_capacity(self, m: int) -> np.ndarray:
        """(n,) ``rho c_p`` of material ``m`` at every particle (its own value where it varies)."""
        n = self.particles.n
        return np.broadcast_to(self.parts[m].heat_capacity(n), (n,))

    def capacity(self) -> np.ndarray:
        """(n,) volumetric heat capacity ``rho c_p`` per particle; a shared (perfect-contact) interface
        particle straddles its two sides and takes their mean."""
        n = self.particles.n
        out = np.empty(n)
        for m, part in enumerate(self.parts):
            idx = np.flatnonzero(self.material_id == m)
            out[idx] = np.broadcast_to(part.heat_capacity(n), (n,))[idx]
        for face in self.interfaces:
            if face.face.twin is None and face.a != face.b:
                other = np.broadcast_to(self.parts[face.b].heat_capacity(n), (n,))[face.face.index]
                out[face.face.index] = 0.5 * (out[face.face.index] + other)
        return out

    def other_side(self) -> np.ndarray:
        """(n,) the material on the far side of each shared interface particle (its own elsewhere)."""
        out = self.material_id.copy()
        for face in self.interfaces:
            if face.face.twin is None:
                out[face.face.index] = face.b
        return out

    def describe(self) -> list[str]:
        """Lines for ``fossph check`` and the log: each material with its particles and conductivity,
        each interface with its materials, particles and contact."""
        lines = []
        for m, (name, part) in enumerate(zip(self.names, self.parts)):
            count = int(np.count_nonzero(self.material_id == m))
            lines.append(f"material {name!r}: {count} particles, k {part.k.description}, "
                         f"rho c_p {float(np.mean(part.rho * part.cp)):.6g}")
        for face in self.interfaces:
            contact = "perfect contact" if face.h_c is None else f"contact conductance h_c = {face.h_c:.6g} W/(m^2 K)"
            lines.append(f"interface {face.name!r}: {self.names[face.a]} | {self.names[face.b]}, "
                         f"{face.face.index.size} points, {contact}")
        return lines


def _as_region(spec, what: str):
    """A region spec checked for its form (strings, boxes, callables, indices, masks)."""
    if isinstance(spec, str) or callable(spec):
        return spec
    if isinstance(spec, tuple) and len(spec) == 2:
        lo, hi = (np.atleast_1d(np.asarray(v, dtype=float)) for v in spec)
        if lo.shape != hi.shape or not np.all(lo <= hi):
            raise InputError(f"{what}: a box region needs lo <= hi of one length, got {spec!r}")
        return ("box", lo, hi)
    arr = np.asarray(spec)
    if arr.dtype == bool or np.issubdtype(arr.dtype, np.integer):
        return arr
    raise InputError(f"{what}: a region is a region name, 'rest', a box (lo, hi), a function of x, "
                     f"indices or a mask; got {spec!r}")


def _claimed(region, particles: Particles, what: str) -> np.ndarray:
    """(n,) bool: the particles the region spec claims (``"rest"`` claims none here)."""
    n = particles.n
    if isinstance(region, str):
        if region == REST:
            return np.zeros(n, dtype=bool)
        if region not in particles.regions:
            known = ", ".join(particles.regions) or "none"
            raise InputError(f"{what}: {region!r} is not a region of the particle set (regions: {known})")
        mask = np.zeros(n, dtype=bool)
        mask[particles.regions[region]] = True
        return mask
    if isinstance(region, tuple):
        _, lo, hi = region
        if lo.size != particles.dim:
            raise InputError(f"{what}: a box region needs {particles.dim} coordinates per corner, got {lo.size}")
        tol = 1e-6 * particles.spacing[:, None]
        return np.all((particles.x >= lo - tol) & (particles.x <= hi + tol), axis=1)
    if callable(region):
        try:
            out = np.asarray(region(particles.x))
        except Exception as err:  # a user's region function
            raise InputError(f"{what}: the region function failed: {err}") from None
        out = np.broadcast_to(out, (n,))
        if out.dtype != bool:
            out = out.astype(float) != 0.0
        return out.copy()
    arr = np.asarray(region)
    if arr.dtype == bool:
        if arr.shape != (n,):
            raise InputError(f"{what}: a mask must have shape ({n},), got {arr.shape}")
        return arr.copy()
    if arr.size and (arr.min() < 0 or arr.max() >= n):
        raise InputError(f"{what}: indices outside 0..{n - 1}")
    mask = np.zeros(n, dtype=bool)
    mask[arr.ravel()] = True
    return mask


def _at(particles: Particles, i: int) -> str:
    return f"particle {i} at (" + ", ".join(f"{c:.6g}" for c in particles.x[i]) + ")"


class Materials:
    """Named materials and their regions (see the module docstring).

    Parameters
    ----------
    materials : ``{name: Material}``, in order (the material id of the output counts from 0 in it).
    regions : ``{name: region}`` for each material; left out, each material's region is the region
        of the particle set with its name (and a lone material takes every particle).
    contact : ``{interface name: h_c}``, the thermal contact conductance [W/(m^2 K)] (>= 0) of
        interfaces in imperfect contact (their particles twinned: :func:`split_interface`);
        ``resistance`` gives ``1 / h_c`` [m^2 K / W] instead.
    """

    def __init__(self, materials: Mapping[str, Material], regions: Mapping[str, Region] | None = None,
                 contact: Mapping[str, float] | None = None, resistance: Mapping[str, float] | None = None):
        if not isinstance(materials, Mapping) or not materials:
            raise InputError("materials: give at least one material, as {name: fossph.Material}")
        for name, mat in materials.items():
            if not isinstance(name, str) or not name:
                raise InputError(f"materials: names must be non-empty strings, got {name!r}")
            if not isinstance(mat, Material):
                raise InputError(f"materials.{name}: expected a fossph.Material, got {type(mat).__name__}")
        self.materials = dict(materials)
        regions = dict(regions or {})
        unknown = sorted(set(regions) - set(self.materials))
        if unknown:
            raise InputError(f"materials: region given for unknown material {unknown[0]!r}")
        self.regions = {name: _as_region(regions.get(name, REST if len(self.materials) == 1 else name),
                                         f"materials.{name}.region") for name in self.materials}
        rests = [name for name, r in self.regions.items() if isinstance(r, str) and r == REST]
        if len(rests) > 1:
            raise InputError(f"materials: {rests[0]!r} and {rests[1]!r} both take region 'rest'; one material may")
        self.contact: dict[str, float] = {}
        for table, values, invert in (("contact", contact, False), ("resistance", resistance, True)):
            for face, value in (values or {}).items():
                try:
                    v = float(value)
                except (TypeError, ValueError):
                    raise InputError(f"interfaces.{face}.{'resistance' if invert else 'h_c'} must be a number, "
                                     f"got {value!r}") from None
                key = "resistance" if invert else "h_c"
                if not np.isfinite(v) or v < 0 or (invert and v == 0):
                    need = "positive and finite" if invert else "non-negative and finite"
                    raise InputError(f"interfaces.{face}.{key} must be {need}, got {value!r}")
                if face in self.contact:
                    raise InputError(f"interfaces.{face}: give h_c or resistance, not both")
                self.contact[face] = 1.0 / v if invert else v

    def resolve(self, particles: Particles) -> MaterialMap:
        """The material of every particle of ``particles`` and the interfaces' materials; one-line
        errors for a region that matches no particle, a particle two materials claim (a shared
        interface particle may be claimed by its two sides), a particle no material claims, a
        contact conductance on an interface that is not twinned (or a twinned one without)."""
        names = list(self.materials)
        n = particles.n
        claims = np.zeros((len(names), n), dtype=bool)
        for m, name in enumerate(names):
            claims[m] = _claimed(self.regions[name], particles, f"materials.{name}.region")
            region = self.regions[name]
            if not (isinstance(region, str) and region == REST) and not claims[m].any():
                raise InputError(f"materials.{name}.region matches no particle")
        shared = np.zeros(n, dtype=bool)
        for face in particles.interfaces.values():
            if face.twin is None:
                shared[face.index] = True
        count = claims.sum(axis=0)
        double = np.flatnonzero((count > 1) & ~(shared & (count == 2)))
        if double.size:
            i = int(double[0])
            both = [names[m] for m in np.flatnonzero(claims[:, i])]
            raise InputError(f"materials.{both[1]}.region: {_at(particles, i)} is claimed by materials "
                             f"{both[0]!r} and {both[1]!r}")
        rest = [m for m, name in enumerate(names) if isinstance(self.regions[name], str) and self.regions[name] == REST]
        material_id = np.full(n, -1, dtype=np.int64)
        first = np.argmax(claims, axis=0)
        material_id[count > 0] = first[count > 0]
        if rest:
            material_id[count == 0] = rest[0]
            if not np.any(count == 0):
                raise InputError(f"materials.{names[rest[0]]}.region: 'rest' matches no particle (the other "
                                 "materials claim every particle)")
        missing = np.flatnonzero(material_id < 0)
        if missing.size:
            raise InputError(f"materials: {_at(particles, int(missing[0]))} belongs to no material "
                             f"({missing.size} such particles); give one material region = 'rest'")
        interfaces = self._interfaces(particles, names, material_id, claims)
        return MaterialMap(particles, names, [self.materials[nm] for nm in names], material_id, interfaces)

    def _interfaces(self, particles: Particles, names, material_id, claims) -> list[InterfaceData]:
        unknown = sorted(set(self.contact) - set(particles.interfaces))
        if unknown:
            known = ", ".join(particles.interfaces) or "none"
            raise InputError(f"interfaces.{unknown[0]}: not an interface of the particle set (interfaces: {known})")
        out = []
        for name, face in particles.interfaces.items():
            sides = []
            for s, side in enumerate(face.sides):
                pool = particles.regions[side]
                if face.twin is None:
                    pool = np.setdiff1d(pool, face.index)
                elif s == 0:
                    pool = face.index
                else:
                    pool = face.twin
                if pool.size == 0:
                    pool = particles.regions[side]
                ids = np.bincount(material_id[pool], minlength=len(names))
                sides.append(int(np.argmax(ids)))
            a, b = sides
            h_c = self.contact.get(name)
            if face.twin is None and h_c is not None:
                raise InputError(f"interfaces.{name}: a contact conductance needs two particles per interface point "
                                 f"(fossph.materials.split_interface, or generate the domain with the contact)")
            if face.twin is not None and h_c is None:
                raise InputError(f"interfaces.{name}: its particles are twinned (imperfect contact) but no h_c or "
                                 "resistance is given")
            if face.twin is None:
                material_id[face.index] = a
            out.append(InterfaceData(name, face, a, b, h_c))
        return out


def regions_from_boxes(particles: Particles, boxes: Mapping[str, tuple], rest: str = REST) -> Particles:
    """``particles`` with regions from boxes ``{name: (lo, hi)}`` (closed; the first box claims a
    particle on two) and the region ``rest`` of the others, and an interface ``"<box>|<other>"`` on
    every box face inside the domain that has particles on it (shared particles, perfect contact,
    normal out of the box): on a lattice whose lines the faces follow, the materials then meet on
    particles and the sharp schemes resolve the interface (docs/method.md)."""
    n, dim = particles.n, particles.dim
    x, d = particles.x, particles.spacing
    tol = 1e-6 * d
    owner = np.full(n, -1, dtype=np.int64)
    names = list(boxes)
    if rest in names:
        raise InputError(f"regions: a box may not be named {rest!r}")
    bounds = []
    for b, name in enumerate(names):
        spec = _as_region(boxes[name], f"regions.{name}")
        if not isinstance(spec, tuple):
            raise InputError(f"regions.{name}: expected a box (lo, hi)")
        _, lo, hi = spec
        if lo.size != dim:
            raise InputError(f"regions.{name}: a box needs {dim} coordinates per corner, got {lo.size}")
        bounds.append((lo, hi))
        inside = np.all((x >= lo - tol[:, None]) & (x <= hi + tol[:, None]), axis=1) & (owner < 0)
        owner[inside] = b
    labels = names + [rest]
    owner[owner < 0] = len(names)
    from scipy.spatial import cKDTree

    tree = cKDTree(x)
    members: dict[int, set[int]] = {r: set(np.flatnonzero(owner == r).tolist()) for r in range(len(labels))}
    faces: dict[tuple[int, int], tuple[list[int], list[np.ndarray]]] = {}
    for b, (lo, hi) in enumerate(bounds):
        mine = np.flatnonzero(owner == b)
        for i in mine:
            # on a face of the box whose particle one spacing out belongs to another region (none: a
            # wall of the domain); a box edge / corner inside the domain takes the faces' mean normal
            normal = np.zeros(dim)
            other = -1
            for a in range(dim):
                for sign, bound in ((-1.0, lo[a]), (1.0, hi[a])):
                    if abs(x[i, a] - bound) > tol[i]:
                        continue
                    probe = x[i].copy()
                    probe[a] += sign * d[i]
                    dist, j = tree.query(probe)
                    if dist <= 0.5 * d[i] and owner[j] != b:
                        normal[a] += sign
                        other = int(owner[j]) if other < 0 else other
            if other < 0:
                continue
            normal /= np.linalg.norm(normal)
            key = (b, other)
            idx, nrm = faces.setdefault(key, ([], []))
            idx.append(int(i))
            nrm.append(normal)
            members[other].add(int(i))
    regions = {label: np.array(sorted(members[r]), dtype=np.int64) for r, label in enumerate(labels) if members[r]}
    interfaces = dict(particles.interfaces)
    for (b, o), (idx, nrm) in faces.items():
        interfaces[f"{labels[b]}|{labels[o]}"] = Interface((labels[b], labels[o]), np.array(idx), np.array(nrm))
    merged = dict(particles.regions)
    merged.update(regions)
    return particles.with_regions(merged, interfaces)


def split_interface(particles: Particles, name: str) -> Particles:
    """``particles`` with the shared particles of interface ``name`` twinned (imperfect contact): each
    keeps side ``a`` and half its volume; a copy at the same place, appended at the end, takes side
    ``b``, the other half and the walls the original is on."""
    from .particles import Wall

    if name not in particles.interfaces:
        known = ", ".join(particles.interfaces) or "none"
        raise InputError(f"interfaces.{name}: not an interface of the particle set (interfaces: {known})")
    face = particles.interfaces[name]
    if face.twin is not None:
        return particles
    n, m = particles.n, face.index.size
    idx = face.index
    twin = np.arange(n, n + m, dtype=np.int64)
    volume = particles.volume.copy()
    volume[idx] *= 0.5
    x = np.vstack([particles.x, particles.x[idx]])
    vol = np.concatenate([volume, volume[idx]])
    spacing = np.concatenate([particles.spacing, particles.spacing[idx]])
    h = np.concatenate([particles.h, particles.h[idx]])
    where = {int(i): int(t) for i, t in zip(idx, twin)}
    walls = {}
    for wname, w in particles.walls.items():
        on = np.isin(w.index, idx)
        extra = np.array([where[int(i)] for i in w.index[on]], dtype=np.int64)
        walls[wname] = Wall(np.concatenate([w.index, extra]), np.vstack([w.normal, w.normal[on]]))
    side_a, side_b = face.sides
    regions = {}
    for rname, members in particles.regions.items():
        if rname == side_b:
            members = np.union1d(np.setdiff1d(members, idx), twin)
        elif rname != side_a:
            members = members.copy()
        regions[rname] = members
    interfaces = dict(particles.interfaces)
    interfaces[name] = Interface(face.sides, idx, face.normal, twin)
    return Particles(x, vol, spacing, h, walls, regions, interfaces)
