"""Exact and reference solutions of the heat equation used to validate the solver.

Every function is vectorised: coordinates and times are NumPy arrays (or scalars)
that broadcast against each other, and the result has the broadcast shape unless
stated otherwise. All problems are posed on the unit interval, square or cube.
Units follow the inputs: temperatures come out in the units of the temperature
arguments, lengths are in the units of the (unit) domain and ``diffusivity`` is
``k / (rho c_p)`` in length^2 / time, so ``diffusivity * t`` is dimensionless
when the domain has unit length.

Contents (case numbers are the paper's, section 5: Jiang, Ouyang et al., Acta Phys. Sin. 60, 090206 (2011)):

* :func:`linear_1d` -- case 1, ``T_t = T_xx`` on [0, 1], ``T(x,0) = 0``,
  ``T(0,t) = 0``, ``T(1,t) = 1``.
* :func:`plate_steady`, :func:`plate` -- case 3, the unit plate with the top wall
  at ``t_top`` and the other three walls at ``t_side`` (Holman's series), steady
  and transient.
* :func:`kirchhoff_steady_1d` -- steady state of case 4,
  ``(k(T) T_x)_x = 0`` with ``k = theta + beta T + gamma T^2``.
* :func:`robin_eigenvalues`, :func:`convective_1d` -- a 1D problem with a
  convective (Robin) wall, for checking Robin boundary particles.
* :func:`sine_mode`, :func:`cube_mode` -- separable sine modes in the unit box
  (any dimension; the 3D fundamental mode).
* :func:`relative_l2` -- the paper's error measure ``||T_s - T_a|| / ||T_a||``.

Invalid arguments raise :class:`fossph.errors.InputError`, which is a
:class:`ValueError`.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.optimize import brentq

from ..errors import InputError
from ..paper_cases import PLATE

__all__ = [
    "linear_1d",
    "plate_steady",
    "plate",
    "plate_nterms",
    "kirchhoff_steady_1d",
    "robin_eigenvalues",
    "convective_1d",
    "sine_mode",
    "cube_mode",
    "relative_l2",
]

_PI = np.pi
# Points are processed in blocks of this many so that (points x modes) work
# arrays stay small whatever the number of points.
_BLOCK = 4096
# Tolerance used to accept coordinates that sit a rounding error outside [0, 1].
_DOMAIN_TOL = 1e-12
# exp(-_PLATE_EXP_CUTOFF) is the size, relative to the leading coefficient, of the
# first mode dropped by the automatic truncation of :func:`plate`.
_PLATE_EXP_CUTOFF = 50.0
# Holman-series terms with n pi (1 - y) above this are dropped (relative size < 1e-17).
_STEADY_EXP_CUTOFF = 40.0
_PLATE_MIN_TERMS = 32
_PLATE_MAX_TERMS = 1000


# --------------------------------------------------------------------------- helpers
def _as_float(name: str, value) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite")
    return arr


def _check_unit(name: str, arr: np.ndarray) -> np.ndarray:
    """Check ``0 <= arr <= 1`` (up to rounding) and clip onto the interval."""
    if arr.size and (arr.min() < -_DOMAIN_TOL or arr.max() > 1.0 + _DOMAIN_TOL):
        raise InputError(f"{name} must lie in [0, 1]")
    return np.clip(arr, 0.0, 1.0)


def _check_time(t: np.ndarray) -> None:
    if t.size and t.min() < 0.0:
        raise InputError("t must be >= 0")


def _check_positive(name: str, value: float) -> float:
    value = float(value)
    if not np.isfinite(value) or value <= 0.0:
        raise InputError(f"{name} must be a finite positive number")
    return value


def _check_nterms(nterms) -> int:
    if isinstance(nterms, bool) or int(nterms) != nterms or nterms < 1:
        raise InputError("nterms must be a positive integer")
    return int(nterms)


# --------------------------------------------------------------------------- case 1
def linear_1d(x, t, nterms: int = 200):
    r"""Case 1 (the paper's eqs. 20-21): ``T_t = T_xx`` on [0, 1], ``T(x,0)=0``, ``T(0)=0``, ``T(1)=1``.

    .. math::

        T(x, t) = x + 2 \sum_{j=1}^{N} \frac{(-1)^j}{j\pi}
                  e^{-(j\pi)^2 t} \sin(j\pi x).

    Parameters
    ----------
    x : array_like
        Positions in [0, 1], any shape (typically ``(n,)``).
    t : array_like
        Dimensionless times ``>= 0`` (``t = diffusivity * time`` for a rod of unit
        length); broadcasts with ``x``.
    nterms : int
        Number ``N`` of series terms. The first dropped term is of size
        ``exp(-((N+1) pi)^2 t) / (N pi)``: the default 200 is exact to rounding
        for ``t >= 1e-4``; use more terms for earlier times.

    Returns
    -------
    ndarray
        ``T`` with the broadcast shape of ``x`` and ``t`` (dimensionless).

    Notes
    -----
    At ``t == 0`` the (slowly converging) series is not used: the initial data
    is returned, 0 for ``x < 1`` and the boundary value 1 at ``x == 1``.
    """
    x = _check_unit("x", _as_float("x", x))
    t = _as_float("t", t)
    _check_time(t)
    nterms = _check_nterms(nterms)
    x, t = np.broadcast_arrays(x, t)
    j = np.arange(1, nterms + 1, dtype=float)
    coef = 2.0 * np.where(j % 2 == 0, 1.0, -1.0) / (j * _PI)          # (N,)
    xf, tf = x.ravel(), t.ravel()
    out = np.empty(xf.shape)
    for s in range(0, xf.size, _BLOCK):
        xb, tb = xf[s:s + _BLOCK, None], tf[s:s + _BLOCK, None]
        terms = coef * np.exp(-((j * _PI) ** 2) * tb) * np.sin(j * _PI * xb)
        out[s:s + _BLOCK] = xb[:, 0] + terms.sum(axis=1)
    out = np.where(tf == 0.0, np.where(xf >= 1.0, 1.0, 0.0), out)
    return out.reshape(x.shape)


# --------------------------------------------------------------------------- case 3
def _sinh_ratio(n: np.ndarray, y: np.ndarray) -> np.ndarray:
    r"""``sinh(n pi y) / sinh(n pi)`` for ``y`` in [0, 1], without overflow.

    Uses ``exp(n pi (y-1)) (1 - exp(-2 n pi y)) / (1 - exp(-2 n pi))``; every
    exponent is ``<= 0``, so large ``n`` only underflows harmlessly to 0.
    """
    npi = n * _PI
    return np.exp(npi * (y - 1.0)) * (-np.expm1(-2.0 * npi * y)) / (-np.expm1(-2.0 * npi))


#: the paper's plate (case 3): the defaults of :func:`plate_steady` and :func:`plate`
_TOP, _SIDE, _INIT = PLATE.dirichlet["ymax"], PLATE.dirichlet["xmin"], PLATE.initial


def plate_steady(x, y, t_top: float = _TOP, t_side: float = _SIDE, nterms: int = 20001):
    r"""Case 3, steady state (the paper's eq. 25): Holman's series for the unit square.

    The wall ``y = 1`` is held at ``t_top``; the walls ``x = 0``, ``x = 1`` and
    ``y = 0`` at ``t_side``:

    .. math::

        T(x, y) = T_s + (T_t - T_s)\,\frac{2}{\pi} \sum_{n=1}^{N}
                  \frac{(-1)^{n+1} + 1}{n} \sin(n\pi x)
                  \frac{\sinh(n\pi y)}{\sinh(n\pi)}

    (only odd ``n`` contribute). The sinh ratio is evaluated as
    ``exp(n pi (y-1)) (1 - exp(-2 n pi y)) / (1 - exp(-2 n pi))`` to avoid overflow.

    Parameters
    ----------
    x, y : array_like
        Coordinates in [0, 1] (metres for the 1 m plate), broadcast together
        (e.g. both ``(n,)``).
    t_top, t_side : float
        Wall temperatures (e.g. degrees C); default the paper's plate (:data:`fossph.paper_cases.PLATE`).
    nterms : int
        Highest ``n`` kept. Terms decay like ``exp(-n pi (1 - y)) / n`` and are
        dropped once they are below ``e^-40`` relative, so the cost is only paid
        near the top wall; the default 20001 is converged to rounding for
        ``y <= 0.9993``. On ``y == 1`` the series is not used (see Notes).

    Returns
    -------
    ndarray
        Temperature with the broadcast shape of ``x`` and ``y``; the centre value
        is ``(t_top + 3 t_side) / 4`` by symmetry (200 C for the paper's walls).

    Notes
    -----
    On the top wall ``y == 1`` the value ``t_top`` is returned for ``0 < x < 1``;
    the two top corners take ``t_side`` (the value of the series there).
    """
    x = _check_unit("x", _as_float("x", x))
    y = _check_unit("y", _as_float("y", y))
    nterms = _check_nterms(nterms)
    t_top, t_side = float(t_top), float(t_side)
    x, y = np.broadcast_arrays(x, y)
    n = np.arange(1, nterms + 1, 2, dtype=float)                       # odd n
    coef = 4.0 / (_PI * n)                                             # (2/pi) * 2/n
    xf, yf = x.ravel(), y.ravel()
    series = np.empty(xf.shape)
    # Sort by y so that each block can drop the modes that have underflowed
    # (term n is below exp(-_STEADY_EXP_CUTOFF) once n pi (1 - y) exceeds it).
    order = np.argsort(yf, kind="stable")
    block = 1024
    for s in range(0, order.size, block):
        idx = order[s:s + block]
        xb, yb = xf[idx, None], yf[idx, None]
        below = yb[yb < 1.0]
        if below.size:
            need = int(np.ceil(_STEADY_EXP_CUTOFF / (_PI * (1.0 - below.max())))) + 1
        else:
            need = 1                                                   # all on y == 1
        nb = n[n <= need] if need < nterms else n
        series[idx] = (coef[:nb.size] * np.sin(nb * _PI * xb) * _sinh_ratio(nb, yb)).sum(axis=1)
    top = (yf == 1.0) & (xf > 0.0) & (xf < 1.0)
    side = (xf == 0.0) | (xf == 1.0)
    series = np.where(top, 1.0, np.where(side, 0.0, series))
    return (t_side + (t_top - t_side) * series).reshape(x.shape)


def _plate_coefficients(m: np.ndarray, n: np.ndarray, t_top: float, t_side: float,
                        t_init: float) -> np.ndarray:
    r"""Double-sine coefficients ``b_mn`` of ``T_init - T_steady`` on the unit square.

    ``T_init - T_steady = sum_{m,n} b_mn sin(m pi x) sin(n pi y)`` with
    ``b_mn = 4 \int\int (T_init - T_steady) sin(m pi x) sin(n pi y) dx dy``:

    * constant part ``c = T_init - T_side``: ``16 c / (m n pi^2)`` for odd ``m``
      and ``n``, zero otherwise;
    * sinh part ``-(T_top - T_side) (4/(m pi)) sin(m pi x) R_m(y)``: only the
      x-mode ``m`` contributes, and
      ``\int_0^1 R_m(y) sin(n pi y) dy = n pi (-1)^{n+1} / ((m^2+n^2) pi^2)``,
      giving ``-8 (T_top - T_side) n (-1)^{n+1} / (m pi^2 (m^2 + n^2))`` for odd ``m``.

    ``m`` (shape ``(M,)``) and ``n`` (shape ``(N,)``) are positive integers; the
    result has shape ``(M, N)``.
    """
    m = np.asarray(m, dtype=float)[:, None]
    n = np.asarray(n, dtype=float)[None, :]
    m_odd = (m % 2 == 1)
    n_odd = (n % 2 == 1)
    const = np.where(m_odd & n_odd, 16.0 * (t_init - t_side) / (m * n * _PI ** 2), 0.0)
    sign = np.where(n_odd, 1.0, -1.0)
    sinh_part = np.where(m_odd, -8.0 * (t_top - t_side) * n * sign / (m * _PI ** 2 * (m ** 2 + n ** 2)), 0.0)
    return const + sinh_part


def plate_nterms(t, diffusivity: float = 1.0) -> int:
    r"""Number of modes per direction that :func:`plate` uses by default.

    ``N = ceil(sqrt(50 / (pi^2 D t_min)))`` clipped to [32, 1000], with ``t_min``
    the smallest positive time requested, so the first dropped mode carries a
    factor ``exp(-(N^2) pi^2 D t) <= e^-50``. At the cap (``D t < 5e-6``) the
    truncation is no longer negligible near the walls.
    """
    t = np.asarray(t, dtype=float)
    positive = t[t > 0.0]
    if positive.size == 0:
        return _PLATE_MIN_TERMS
    d = _check_positive("diffusivity", diffusivity)
    n = int(np.ceil(np.sqrt(_PLATE_EXP_CUTOFF / (_PI ** 2 * d * positive.min()))))
    return int(min(max(n, _PLATE_MIN_TERMS), _PLATE_MAX_TERMS))


def plate(x, y, t, t_top: float = _TOP, t_side: float = _SIDE, t_init: float = _INIT,
          diffusivity: float = 1.0, nterms: int | None = None):
    r"""Case 3, transient: the unit plate starting at ``t_init`` with fixed wall values.

    ``T_t = D (T_xx + T_yy)`` on the unit square, ``T(x, y, 0) = t_init``, the wall
    ``y = 1`` at ``t_top`` and the other walls at ``t_side``. With ``S`` the steady
    field of :func:`plate_steady`,

    .. math::

        T = S(x, y) + \sum_{m\ \mathrm{odd}} \sum_{n \ge 1} b_{mn}
            \sin(m\pi x) \sin(n\pi y)\, e^{-(m^2+n^2)\pi^2 D t},

    where ``b_mn`` are the double-sine coefficients of ``t_init - S``:

    .. math::

        b_{mn} = \frac{16 (T_i - T_s)}{m n \pi^2}[m, n\ \mathrm{odd}]
               - \frac{8 (T_t - T_s)\, n (-1)^{n+1}}{m \pi^2 (m^2 + n^2)}[m\ \mathrm{odd}].

    The double sum is evaluated as a matrix product (points x modes), so it is
    cheap for thousands of points.

    Parameters
    ----------
    x, y : array_like
        Coordinates in [0, 1] (m), broadcast together with ``t``.
    t : array_like
        Times ``>= 0`` (s when ``D`` is in m^2/s).
    t_top, t_side, t_init : float
        Top-wall, side/bottom-wall and initial temperatures (e.g. C); default the paper's plate.
    diffusivity : float
        ``D = k / (rho c_p)`` (m^2/s); the paper's plate has ``D = 1``.
    nterms : int or None
        Modes per direction, ``m, n = 1..nterms``. ``None`` picks
        :func:`plate_nterms` from the smallest positive time, which converges the
        series to ~1e-10 C for ``D t >= 5e-6``.

    Returns
    -------
    ndarray
        Temperature with the broadcast shape of ``x``, ``y`` and ``t``.

    Notes
    -----
    At ``t == 0`` the initial data is returned: ``t_init`` at interior points and
    the wall values (as in :func:`plate_steady`) on the boundary.
    """
    x = _check_unit("x", _as_float("x", x))
    y = _check_unit("y", _as_float("y", y))
    t = _as_float("t", t)
    _check_time(t)
    d = _check_positive("diffusivity", diffusivity)
    t_top, t_side, t_init = float(t_top), float(t_side), float(t_init)
    nterms = plate_nterms(t, d) if nterms is None else _check_nterms(nterms)
    x, y, t = np.broadcast_arrays(x, y, t)
    steady = plate_steady(x, y, t_top, t_side)

    m = np.arange(1, nterms + 1, 2, dtype=float)                      # only odd m contribute
    n = np.arange(1, nterms + 1, dtype=float)
    b = _plate_coefficients(m, n, t_top, t_side, t_init)             # (M, N)
    xf, yf, tf = x.ravel(), y.ravel(), t.ravel()
    decay = _PI ** 2 * d
    transient = np.empty(xf.shape)
    for s in range(0, xf.size, _BLOCK):
        xb, yb, tb = xf[s:s + _BLOCK, None], yf[s:s + _BLOCK, None], tf[s:s + _BLOCK, None]
        xm = np.sin(m * _PI * xb) * np.exp(-(m ** 2) * decay * tb)    # (P, M)
        yn = np.sin(n * _PI * yb) * np.exp(-(n ** 2) * decay * tb)    # (P, N)
        transient[s:s + _BLOCK] = np.einsum("pn,pn->p", xm @ b, yn)
    out = steady.ravel() + transient

    interior = (xf > 0.0) & (xf < 1.0) & (yf > 0.0) & (yf < 1.0)
    initial = np.where(interior, t_init, steady.ravel())
    out = np.where(tf == 0.0, initial, out)
    return out.reshape(x.shape)


# --------------------------------------------------------------------------- case 4
def kirchhoff_steady_1d(x, theta: float, beta: float, gamma: float,
                        t_left: float = 0.0, t_right: float = 1.0):
    r"""Steady state of ``(k(T) T_x)_x = 0`` on [0, 1], ``k = theta + beta T + gamma T^2``.

    With the Kirchhoff potential ``K(T) = theta T + beta T^2/2 + gamma T^3/3``
    (``K' = k``) the equation reads ``K(T)_xx = 0``, so

    .. math::

        K(T(x)) = (1 - x) K(T_L) + x K(T_R),

    and the heat flux ``-k(T) T_x = K(T_L) - K(T_R)`` is constant. ``K`` is strictly
    monotone on ``[min(T_L, T_R), max(T_L, T_R)]`` when ``k > 0`` there, and is
    inverted point by point with a bracketed (safeguarded) Newton iteration,
    vectorised over all points.

    Parameters
    ----------
    x : array_like
        Positions in [0, 1], any shape.
    theta, beta, gamma : float
        Conductivity coefficients (W/(m K), W/(m K^2), W/(m K^3) or dimensionless).
    t_left, t_right : float
        Boundary temperatures ``T(0)`` and ``T(1)``.

    Returns
    -------
    ndarray
        ``T(x)``, same shape as ``x``, to about 1e-14 relative accuracy.

    Raises
    ------
    InputError (a ValueError)
        If ``k(T) <= 0`` somewhere on ``[min(t_left, t_right), max(t_left, t_right)]``.
    """
    x = _check_unit("x", _as_float("x", x))
    theta, beta, gamma = float(theta), float(beta), float(gamma)
    t_left, t_right = float(t_left), float(t_right)
    for name, v in (("theta", theta), ("beta", beta), ("gamma", gamma),
                    ("t_left", t_left), ("t_right", t_right)):
        if not np.isfinite(v):
            raise InputError(f"{name} must be finite")

    def k(temp):
        return theta + beta * temp + gamma * temp * temp

    def kpot(temp):
        return temp * (theta + temp * (beta / 2.0 + temp * gamma / 3.0))

    lo, hi = min(t_left, t_right), max(t_left, t_right)
    candidates = [lo, hi]
    if gamma != 0.0 and lo < -beta / (2.0 * gamma) < hi:
        candidates.append(-beta / (2.0 * gamma))                       # vertex of k
    kmin = min(k(c) for c in candidates)
    if kmin <= 0.0:
        raise InputError(
            f"k(T) = {theta} + {beta} T + {gamma} T^2 is not positive on [{lo}, {hi}] "
            f"(minimum {kmin:.6g}); the steady state is not well defined")
    if lo == hi:
        return np.full(x.shape, lo)

    target = (1.0 - x) * kpot(t_left) + x * kpot(t_right)
    a = np.full(x.shape, lo)
    b = np.full(x.shape, hi)
    # K is increasing: K(a) <= target <= K(b). Start from linear interpolation in K.
    ka, kb = kpot(lo), kpot(hi)
    temp = lo + (hi - lo) * np.clip((target - ka) / (kb - ka), 0.0, 1.0)
    scale = max(abs(ka), abs(kb), 1e-300)
    for _ in range(100):
        f = kpot(temp) - target
        a = np.where(f < 0.0, temp, a)
        b = np.where(f > 0.0, temp, b)
        newton = temp - f / k(temp)
        bisect = 0.5 * (a + b)
        inside = (newton >= a) & (newton <= b)
        new = np.where(inside, newton, bisect)
        step = np.abs(new - temp)
        temp = new
        if np.all((step <= 1e-15 * max(abs(lo), abs(hi), 1.0)) | (np.abs(f) <= 1e-16 * scale)):
            break
    # exact boundary values
    temp = np.where(x == 0.0, t_left, np.where(x == 1.0, t_right, temp))
    return temp


# --------------------------------------------------------------------------- Robin
@lru_cache(maxsize=64)
def _robin_roots(H: float, nmodes: int) -> tuple[float, ...]:
    def f(mu):
        return mu * np.cos(mu) + H * np.sin(mu)

    roots = []
    for k in range(1, nmodes + 1):
        a, b = (k - 0.5) * _PI, k * _PI
        roots.append(brentq(f, a, b, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200))
    return tuple(roots)


def robin_eigenvalues(H: float, nmodes: int) -> np.ndarray:
    r"""Positive roots ``mu_n`` of ``mu cos(mu) + H sin(mu) = 0`` (``tan mu = -mu / H``).

    These are the eigenvalues of ``-X'' = mu^2 X`` on [0, 1] with ``X(0) = 0`` and
    the Robin condition ``X'(1) + H X(1) = 0``; the eigenfunctions are
    ``sin(mu_n x)``. For ``H > 0`` there is exactly one root in each interval
    ``((n - 1/2) pi, n pi)``, found with :func:`scipy.optimize.brentq`.

    Parameters
    ----------
    H : float
        Biot number ``h L / k > 0`` (dimensionless).
    nmodes : int
        Number of roots.

    Returns
    -------
    ndarray, shape (nmodes,)
        Increasing roots ``mu_1 < mu_2 < ...``.
    """
    H = _check_positive("H", H)
    nmodes = _check_nterms(nmodes)
    return np.array(_robin_roots(H, nmodes))


def convective_1d(x, t, H: float, t_inf: float, amplitudes=(1.0,)):
    r"""1D heat equation with a convective wall, exact by eigenfunction expansion.

    ``T_t = T_xx`` on [0, 1], ``T(0, t) = 0`` and ``-T_x(1, t) = H (T(1, t) - t_inf)``.
    For the initial data ``T(x, 0) = S(x) + sum_n a_n sin(mu_n x)`` the solution is

    .. math::

        T(x, t) = S(x) + \sum_{n=1}^{N} a_n \sin(\mu_n x)\, e^{-\mu_n^2 t},
        \qquad S(x) = \frac{H\, t_\infty\, x}{1 + H},

    with ``mu_n`` from :func:`robin_eigenvalues`.

    Parameters
    ----------
    x : array_like
        Positions in [0, 1].
    t : array_like
        Dimensionless times ``>= 0``; broadcasts with ``x``.
    H : float
        Biot number (> 0).
    t_inf : float
        Ambient temperature.
    amplitudes : sequence of float
        ``a_1 .. a_N``, the amplitudes of the eigenmodes in the initial data.

    Returns
    -------
    ndarray
        ``T`` with the broadcast shape of ``x`` and ``t``.
    """
    x = _check_unit("x", _as_float("x", x))
    t = _as_float("t", t)
    _check_time(t)
    amps = _as_float("amplitudes", amplitudes).ravel()
    t_inf = float(t_inf)
    H = _check_positive("H", H)
    x, t = np.broadcast_arrays(x, t)
    out = H * t_inf * x / (1.0 + H)
    if amps.size:
        mu = robin_eigenvalues(H, amps.size)
        out = out + (amps * np.sin(mu * x[..., None]) * np.exp(-(mu ** 2) * t[..., None])).sum(axis=-1)
    return out


# --------------------------------------------------------------------------- sine modes
def sine_mode(points, t, diffusivity: float = 1.0, wavenumbers=None):
    r"""Separable sine mode of ``T_t = D laplace(T)`` in the unit box ``[0, 1]^dim``.

    .. math::

        T(\mathbf{x}, t) = \prod_{a=1}^{dim} \sin(m_a \pi x_a)\;
                           e^{-\pi^2 (\sum_a m_a^2) D t},

    which vanishes on every face (homogeneous Dirichlet data).

    Parameters
    ----------
    points : array_like, shape (n, dim)
        Particle positions in the unit box (a 1D array of shape ``(n,)`` is taken
        as ``dim = 1``).
    t : array_like
        Times ``>= 0``, scalar or shape ``(n,)``.
    diffusivity : float
        ``D`` (length^2 / time).
    wavenumbers : sequence of ``dim`` numbers, optional
        ``m_a``; default all 1 (the fundamental mode).

    Returns
    -------
    ndarray, shape (n,)
    """
    pts = _as_float("points", points)
    if pts.ndim == 1:
        pts = pts[:, None]
    if pts.ndim != 2:
        raise InputError("points must have shape (n, dim)")
    pts = _check_unit("points", pts)
    dim = pts.shape[1]
    t = _as_float("t", t)
    _check_time(t)
    d = _check_positive("diffusivity", diffusivity)
    if wavenumbers is None:
        m = np.ones(dim)
    else:
        m = _as_float("wavenumbers", wavenumbers).ravel()
        if m.size != dim:
            raise InputError(f"wavenumbers must have {dim} entries, one per axis")
    shape = np.prod(np.sin(m * _PI * pts), axis=1)
    return shape * np.exp(-(_PI ** 2) * np.sum(m ** 2) * d * t)


def cube_mode(points, t, diffusivity: float = 1.0):
    r"""Fundamental mode in the unit cube:
    ``T = sin(pi x) sin(pi y) sin(pi z) exp(-3 pi^2 D t)``.

    Parameters
    ----------
    points : array_like, shape (n, 3)
    t : array_like
        Times ``>= 0``, scalar or shape ``(n,)``.
    diffusivity : float
        ``D`` (length^2 / time).

    Returns
    -------
    ndarray, shape (n,)
    """
    pts = _as_float("points", points)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError("points must have shape (n, 3)")
    return sine_mode(pts, t, diffusivity)


# --------------------------------------------------------------------------- errors
def relative_l2(numerical, exact) -> float:
    r"""Relative Euclidean error ``||a - b||_2 / ||b||_2`` (the paper's ``E2``).

    Parameters
    ----------
    numerical, exact : array_like
        Same shape; all entries enter one Euclidean norm.

    Raises
    ------
    InputError (a ValueError)
        If the shapes differ or ``||exact|| == 0``.
    """
    a = np.asarray(numerical, dtype=float)
    b = np.asarray(exact, dtype=float)
    if a.shape != b.shape:
        raise InputError(f"shapes differ: {a.shape} vs {b.shape}")
    norm = np.linalg.norm(b.ravel())
    if norm == 0.0:
        raise InputError("the exact solution has zero norm; relative error undefined")
    return float(np.linalg.norm((a - b).ravel()) / norm)
