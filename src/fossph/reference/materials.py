"""Exact solutions of heat conduction through several materials, with perfect or imperfect contact.

Each is a small class built from its parameters (checked: one-line :class:`fossph.errors.InputError`)
whose methods evaluate the field, vectorised over points (and times). A contact conductance ``h_c``
[W/(m^2 K)] carries the flux ``q = h_c (T_a - T_b)`` across an interface from side a to side b; the
temperature jumps there, so a point on the interface belongs to one side or the other: the methods
take which (a mask) where that matters. ``None`` is perfect contact (T and the flux continuous).

* :class:`LayeredWall` -- steady 1D conduction through any number of layers (conductivities ``k_i``,
  thicknesses ``L_i``), contact conductances between layers, a fixed temperature or convection
  ``(h, T_inf)`` at each end. With the total resistance ``R = R_0 + sum_i L_i / k_i + sum_j 1 / h_c,j
  + R_1`` (``R_end = 1 / h`` for convection, 0 for a fixed temperature) the flux is ``q = (T_0 - T_1)
  / R`` in +x, and T is linear in each layer, falling by ``q L_i / k_i`` across it and ``q / h_c``
  across a contact (Incropera & DeWitt, Fundamentals of Heat and Mass Transfer, section 3.1).
* :class:`InsulatedWire` -- steady radial conduction in a wire of radius ``a`` (``k_w``, uniform
  source ``q``) inside insulation to radius ``b`` (``k_i``), convection ``h`` to ``T_inf`` outside:

      T(r) = T_a + q (a^2 - r^2) / (4 k_w)               (r <= a)
      T(r) = T_b + q a^2 ln(b / r) / (2 k_i)              (a <= r <= b)
      T_b = T_inf + q a^2 / (2 b h),   T_a = T(a+) + q a / (2 h_c)

  so the centre is ``T_inf + q a^2 / (4 k_w) [1 + 2 (k_w / k_i) ln(b / a) + 2 k_w / (b h) + 2 k_w / (a h_c)]``
  (the last term only with a contact conductance ``h_c`` at ``r = a``).
* :class:`SemiInfiniteContact` -- two semi-infinite bodies (1D) brought into contact at ``t = 0``:
  body 1 at ``T_1`` on ``x < 0``, body 2 at ``T_2`` on ``x > 0``, effusivities ``e = sqrt(k rho c_p)``,
  diffusivities ``alpha = k / (rho c_p)``. In perfect contact the interface takes at once the contact
  temperature ``T_c = (e_1 T_1 + e_2 T_2) / (e_1 + e_2)`` and

      T = T_1 + (T_c - T_1) erfc(-x / (2 sqrt(alpha_1 t)))   (x < 0)
      T = T_2 + (T_c - T_2) erfc( x / (2 sqrt(alpha_2 t)))   (x > 0).

  With a contact conductance ``h_c``, by the Laplace transform (Carslaw & Jaeger, Conduction of Heat
  in Solids, 2nd ed., 1959, section 2.15 and appendix V), with ``H = h_c (1 / e_1 + 1 / e_2)``,
  ``xi = |x| / sqrt(alpha)`` of the body and ``F(xi, t) = erfc(xi / (2 sqrt t)) - exp(H xi + H^2 t)
  erfc(xi / (2 sqrt t) + H sqrt t)``:

      T = T_1 - (T_1 - T_2) e_2 / (e_1 + e_2) F(xi_1, t)     (x <= 0, body 1)
      T = T_2 + (T_1 - T_2) e_1 / (e_1 + e_2) F(xi_2, t)     (x >= 0, body 2),

  the flux across ``q = h_c (T_1 - T_2) exp(H^2 t) erfc(H sqrt t)``; ``h_c -> inf`` is perfect contact.
  The product ``exp(.) erfc(.)`` is evaluated as ``exp(-xi^2 / (4 t)) erfcx(.)`` (no overflow).

Used by ``tests/reference/test_materials_exact.py`` and the "materials and radiation" section of
``fossph validate``; docs/method.md ("Materials and interfaces") describes the schemes they check.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.special import erfc, erfcx

from ..errors import InputError

__all__ = ["LayeredWall", "InsulatedWire", "SemiInfiniteContact"]

End = float | tuple[float, float]


def _positive(name: str, value, allow_inf: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not (v > 0.0 and (np.isfinite(v) or (allow_inf and v == np.inf))):
        raise InputError(f"{name} must be positive{'' if allow_inf else ' and finite'}, got {value!r}")
    return v


def _finite(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(v):
        raise InputError(f"{name} must be finite, got {value!r}")
    return v


def _contact(name: str, value) -> float | None:
    """A contact conductance: None or inf is perfect contact (returned as None)."""
    if value is None:
        return None
    v = _positive(name, value, allow_inf=True)
    return None if v == np.inf else v


def _end(name: str, spec: End) -> tuple[float, float]:
    """``(T_ref, R)``: a fixed temperature (R = 0) or convection ``(h, T_inf)`` (R = 1 / h)."""
    if isinstance(spec, tuple | list):
        if len(spec) != 2:
            raise InputError(f"{name}: convection is (h, t_inf), got {spec!r}")
        h = _positive(f"{name}.h", spec[0], allow_inf=True)
        return _finite(f"{name}.t_inf", spec[1]), 1.0 / h
    return _finite(name, spec), 0.0


class LayeredWall:
    """Steady conduction through a wall of layers (see the module docstring).

    Parameters
    ----------
    k, thickness : per layer, left to right (``k_i > 0`` [W/(m K)], ``L_i > 0`` [m]).
    left, right : the ends: a number (fixed surface temperature) or ``(h, t_inf)`` (convection with
        the fluid at ``t_inf``: ``q = h (t_inf - T)`` into the wall at the left end, ``q = h (T - t_inf)``
        out at the right).
    contact : one entry per inner face (``len(k) - 1``): the contact conductance ``h_c`` there, or
        None (perfect contact); None for all perfect.
    origin : x of the left end.

    Attributes
    ----------
    flux : the heat flux ``q`` [W/m^2] in +x, the same through every layer.
    faces : (layers + 1,) x of the ends and inner faces.
    t_left, t_right : (layers,) T at the left and right face of each layer (a contact jump lies
        between ``t_right[i]`` and ``t_left[i + 1]``).
    """

    def __init__(self, k: Sequence[float], thickness: Sequence[float], left: End, right: End,
                 contact: Sequence[float | None] | None = None, origin: float = 0.0):
        k = [_positive(f"k[{i}]", v) for i, v in enumerate(np.atleast_1d(np.asarray(k, dtype=object)))]
        L = [_positive(f"thickness[{i}]", v) for i, v in enumerate(np.atleast_1d(np.asarray(thickness, dtype=object)))]
        if len(k) != len(L):
            raise InputError(f"thickness: {len(L)} layers given for {len(k)} conductivities")
        m = len(k)
        contact = [None] * (m - 1) if contact is None else list(contact)
        if len(contact) != m - 1:
            raise InputError(f"contact: one entry per inner face ({m - 1}), got {len(contact)}")
        self.k = np.array(k)
        self.thickness = np.array(L)
        self.contact = [_contact(f"contact[{j}]", c) for j, c in enumerate(contact)]
        t0, r0 = _end("left", left)
        t1, r1 = _end("right", right)
        jumps = np.array([0.0 if c is None else 1.0 / c for c in self.contact])
        drops = self.thickness / self.k
        self.resistance = float(r0 + drops.sum() + jumps.sum() + r1)
        self.flux = (t0 - t1) / self.resistance
        self.faces = _finite("origin", origin) + np.concatenate(([0.0], np.cumsum(self.thickness)))
        # T at each layer's left face: the left surface, then across each layer and each contact
        steps = np.concatenate(([0.0], drops[:-1] + jumps))
        self.t_left = t0 - self.flux * (r0 + np.cumsum(steps))
        self.t_right = self.t_left - self.flux * drops

    def layer(self, x, right_side=None) -> np.ndarray:
        """The layer index of each x; on an inner face the left layer, or the right one where
        ``right_side`` (a mask broadcasting with x) is True."""
        x = np.asarray(x, dtype=float)
        span = self.faces[-1] - self.faces[0]
        tol = 1e-12 * span
        if x.size and (x.min() < self.faces[0] - tol or x.max() > self.faces[-1] + tol):
            raise InputError(f"x must lie in [{self.faces[0]:g}, {self.faces[-1]:g}]")
        inner = self.faces[1:-1]
        i = np.searchsorted(inner, x - tol, side="left")  # on a face: the layer to its left
        if right_side is not None:
            on = np.any(np.abs(x[..., None] - inner) <= tol, axis=-1) if inner.size else np.zeros(x.shape, bool)
            i = np.where(on & np.asarray(right_side, dtype=bool), i + 1, i)
        return i

    def temperature(self, x, right_side=None) -> np.ndarray:
        """T at x (any shape); on an inner face with a contact jump the left layer's value unless
        ``right_side`` marks the point as the right layer's."""
        x = np.asarray(x, dtype=float)
        i = self.layer(x, right_side)
        return self.t_left[i] - self.flux * (x - self.faces[i]) / self.k[i]

    def gradient(self, x, right_side=None) -> np.ndarray:
        """dT/dx at x: ``-q / k_i`` of the layer."""
        return -self.flux / self.k[self.layer(x, right_side)]


class InsulatedWire:
    """Steady temperature of a heated wire inside insulation, cooled by convection (module docstring).

    Parameters
    ----------
    a, b : radii of the wire and of the insulation (``0 < a < b``) [m].
    k_wire, k_insulation : conductivities [W/(m K)].
    source : heat source in the wire [W/m^3].
    h : convection coefficient at ``r = b`` [W/(m^2 K)] (``inf``: T = t_inf there).
    t_inf : fluid temperature.
    contact : contact conductance ``h_c`` at ``r = a`` (None: perfect contact).
    """

    def __init__(self, a: float, b: float, k_wire: float, k_insulation: float, source: float, h: float,
                 t_inf: float = 0.0, contact: float | None = None):
        self.a = _positive("a", a)
        self.b = _positive("b", b)
        if not self.a < self.b:
            raise InputError(f"b must exceed a, got a = {a!r}, b = {b!r}")
        self.k_wire = _positive("k_wire", k_wire)
        self.k_insulation = _positive("k_insulation", k_insulation)
        self.source = _finite("source", source)
        self.h = _positive("h", h, allow_inf=True)
        self.t_inf = _finite("t_inf", t_inf)
        self.contact = _contact("contact", contact)
        q, a_ = self.source, self.a
        #: the heat flux [W/m^2] out through r = a and r = b (all the wire's heat leaves radially)
        self.flux_a = q * a_ / 2.0
        self.flux_b = q * a_ ** 2 / (2.0 * self.b)
        #: T at the outer surface, just outside and just inside r = a
        self.t_surface = self.t_inf + self.flux_b / self.h
        self.t_interface_outer = self.t_surface + q * a_ ** 2 * np.log(self.b / a_) / (2.0 * self.k_insulation)
        self.t_interface_inner = self.t_interface_outer + (0.0 if self.contact is None else self.flux_a / self.contact)

    @property
    def centre(self) -> float:
        """``T(0) = t_inf + q a^2 / (4 k_w) [1 + 2 (k_w / k_i) ln(b / a) + 2 k_w / (b h) + 2 k_w / (a h_c)]``."""
        return float(self.t_interface_inner + self.source * self.a ** 2 / (4.0 * self.k_wire))

    def inside(self, r, wire=None) -> np.ndarray:
        """Whether each r is in the wire: ``r < a``, on ``r = a`` (to 1e-9 relative) the wire unless
        ``wire`` (a mask broadcasting with r) says otherwise."""
        r = np.asarray(r, dtype=float)
        on = np.abs(r - self.a) <= 1e-9 * self.a
        core = r < self.a
        if wire is None:
            return core | on
        return np.where(on, np.asarray(wire, dtype=bool), core)

    def temperature(self, r, wire=None) -> np.ndarray:
        """T at radius r (any shape, ``0 <= r <= b``); see :meth:`inside` for points on ``r = a``."""
        r = np.asarray(r, dtype=float)
        if r.size and (r.min() < 0.0 or r.max() > self.b * (1 + 1e-9)):
            raise InputError(f"r must lie in [0, {self.b:g}]")
        core = self.t_interface_inner + self.source * (self.a ** 2 - r ** 2) / (4.0 * self.k_wire)
        with np.errstate(divide="ignore"):
            shell = self.t_surface + self.source * self.a ** 2 * np.log(self.b / np.maximum(r, 1e-300)) / (
                2.0 * self.k_insulation)
        return np.where(self.inside(r, wire), core, shell)

    def at(self, points, wire=None) -> np.ndarray:
        """T at points (m, dim) of a cross-section centred on the origin (``r = |x|``)."""
        pts = np.asarray(points, dtype=float)
        return self.temperature(np.linalg.norm(pts.reshape(pts.shape[0], -1), axis=1), wire)

    def radial_flux(self, r, wire=None) -> np.ndarray:
        """``-k dT/dr`` [W/m^2] at r: ``q r / 2`` in the wire, ``q a^2 / (2 r)`` in the insulation."""
        r = np.asarray(r, dtype=float)
        with np.errstate(divide="ignore"):
            shell = self.source * self.a ** 2 / (2.0 * np.maximum(r, 1e-300))
        return np.where(self.inside(r, wire), self.source * r / 2.0, shell)


class SemiInfiniteContact:
    """Two semi-infinite bodies brought into contact at ``t = 0`` (1D; see the module docstring).

    Parameters
    ----------
    k1, rho_cp1, t1 : conductivity, volumetric heat capacity and initial temperature of body 1 (x < 0).
    k2, rho_cp2, t2 : the same for body 2 (x > 0).
    contact : contact conductance ``h_c`` at ``x = 0`` (None: perfect contact).
    """

    def __init__(self, k1: float, rho_cp1: float, t1: float, k2: float, rho_cp2: float, t2: float,
                 contact: float | None = None):
        self.k1, self.k2 = _positive("k1", k1), _positive("k2", k2)
        self.rho_cp1, self.rho_cp2 = _positive("rho_cp1", rho_cp1), _positive("rho_cp2", rho_cp2)
        self.t1, self.t2 = _finite("t1", t1), _finite("t2", t2)
        self.contact = _contact("contact", contact)
        #: effusivities sqrt(k rho c_p) and diffusivities k / (rho c_p)
        self.e1, self.e2 = np.sqrt(self.k1 * self.rho_cp1), np.sqrt(self.k2 * self.rho_cp2)
        self.alpha1, self.alpha2 = self.k1 / self.rho_cp1, self.k2 / self.rho_cp2
        #: the contact temperature of perfect contact ``(e_1 T_1 + e_2 T_2) / (e_1 + e_2)``
        self.contact_temperature = (self.e1 * self.t1 + self.e2 * self.t2) / (self.e1 + self.e2)
        #: ``H = h_c (1 / e_1 + 1 / e_2)`` [1/sqrt(s)] (None in perfect contact)
        self.H = None if self.contact is None else self.contact * (1.0 / self.e1 + 1.0 / self.e2)

    def _shape(self, xi: np.ndarray, t: np.ndarray) -> np.ndarray:
        """``F(xi, t)`` of the module docstring (``erfc(xi / (2 sqrt t))`` in perfect contact)."""
        z = xi / (2.0 * np.sqrt(t))
        if self.H is None:
            return erfc(z)
        s = self.H * np.sqrt(t)
        return erfc(z) - np.exp(-z * z) * erfcx(z + s)

    def body1(self, x, first=None) -> np.ndarray:
        """Whether each x is in body 1: ``x < 0``; on ``x = 0`` body 1 unless ``first`` (a mask) says not."""
        x = np.asarray(x, dtype=float)
        if first is None:
            return x <= 0.0
        return np.where(x == 0.0, np.asarray(first, dtype=bool), x < 0.0)

    def temperature(self, x, t, first=None) -> np.ndarray:
        """T at x and t > 0 (broadcast); on ``x = 0`` body 1's value unless ``first`` marks body 2's."""
        x = np.asarray(x, dtype=float)
        t = np.asarray(t, dtype=float)
        if t.size and t.min() <= 0.0:
            raise InputError("t must be > 0 (at t = 0 the bodies are at t1 and t2)")
        x, t = np.broadcast_arrays(x, t)
        one = self.body1(x, None if first is None else np.broadcast_to(first, x.shape))
        dT = self.t1 - self.t2
        w1, w2 = self.e2 / (self.e1 + self.e2), self.e1 / (self.e1 + self.e2)
        T1 = self.t1 - dT * w1 * self._shape(np.abs(x) / np.sqrt(self.alpha1), t)
        T2 = self.t2 + dT * w2 * self._shape(np.abs(x) / np.sqrt(self.alpha2), t)
        return np.where(one, T1, T2)

    def interface_temperatures(self, t) -> tuple[np.ndarray, np.ndarray]:
        """``(T(0-), T(0+))`` at t > 0: both ``T_c`` in perfect contact."""
        t = np.asarray(t, dtype=float)
        zero = np.zeros_like(t)
        return (self.temperature(zero, t, np.ones_like(t, dtype=bool)),
                self.temperature(zero, t, np.zeros_like(t, dtype=bool)))

    def flux(self, t) -> np.ndarray:
        """The heat flux [W/m^2] from body 1 into body 2 at t > 0: ``e_1 e_2 / (e_1 + e_2) (T_1 - T_2) /
        sqrt(pi t)`` in perfect contact, ``h_c (T_1 - T_2) erfcx(H sqrt t)`` with a contact conductance."""
        t = np.asarray(t, dtype=float)
        if t.size and t.min() <= 0.0:
            raise InputError("t must be > 0")
        dT = self.t1 - self.t2
        if self.contact is None or self.H is None:
            return self.e1 * self.e2 / (self.e1 + self.e2) * dT / np.sqrt(np.pi * t)
        return self.contact * dT * erfcx(self.H * np.sqrt(t))
