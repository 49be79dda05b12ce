"""A fourth-order, L-stable singly diagonally implicit Runge-Kutta method: ``sdirk4``.

Hairer and Wanner's SDIRK4 (Solving ODEs II, Table 6.5: five stages, ``gamma = 1/4``,
stiffly accurate, L-stable) with its embedded third-order solution for the error estimate. With the
semi-discrete system written as ``dy/dt = F(t, T)``, ``y = M_ff T_f + M_fd g(t)`` (``M`` the mass
operator of a compact scheme, the identity otherwise), stage i solves

    y_i - h gamma F(t + c_i h, T_i) = y_n + h sum_{j<i} a_ij F_j

for the free temperatures of ``T_i``: one factorisation of ``M_ff - h gamma L_ff`` per step size
serves all five stages (linear problems), Newton's method otherwise. The new field is the last
stage (stiffly accurate); the local error estimate is ``M_ff^-1 h sum_j (b_j - bhat_j) F_j``, of
order 3, which the adaptive controller uses (:attr:`SDIRK4.error_order`).

Its order does not waste a fourth-order spatial scheme (``scheme="fourth-order"``); L-stability
damps the stiff modes of discontinuous data in one step.
"""

from __future__ import annotations

import numpy as np

from .implicit import ImplicitIntegrator
from .solvers import round_gamma

GAMMA = 0.25
#: stage coefficients a_ij (lower triangle; the diagonal is GAMMA)
A = (
    (),
    (1 / 2,),
    (17 / 50, -1 / 25),
    (371 / 1360, -137 / 2720, 15 / 544),
    (25 / 24, -49 / 48, 125 / 16, -85 / 12),
)
C = (1 / 4, 3 / 4, 11 / 20, 1 / 2, 1.0)
#: b - bhat: the weights of the error estimate (b = the last row of A with GAMMA; bhat of order 3)
E = (25 / 24 - 59 / 48, -49 / 48 + 17 / 96, 125 / 16 - 225 / 32, 0.0, 1 / 4)


class SDIRK4(ImplicitIntegrator):
    """Five-stage SDIRK of order 4, L-stable, with an embedded order-3 error estimate."""

    name = "sdirk4"
    order = 4
    #: order of the embedded estimate (the controller's step exponent is 1 / (error_order + 1))
    error_order = 3
    needs_history = 0

    def trial(self, model, t: float, T: np.ndarray, h: float, estimate: bool = False):
        P = self.problem(model)
        x = T[P.free]
        y0 = P.action(t, x)
        gamma = round_gamma(GAMMA * h)
        F: list[np.ndarray] = []
        guess = x
        for i in range(5):
            rhs = y0.copy()
            for a, f in zip(A[i], F):
                rhs += (h * a) * f
            ti = t + C[i] * h
            xi, its = P.solve_step(ti, gamma, rhs, guess, self.newton_tol)
            self.newton_iterations += its
            guess = xi
            if i < 4 or estimate:
                F.append(P.rate_free(ti, xi))
        err = None
        if estimate:
            e = np.zeros_like(x)
            for w, f in zip(E, F):
                if w != 0.0:
                    e += (h * w) * f
            err = P.unmass(e)
        out = T.copy()
        out[P.free] = xi
        model.constrain(t + h, out)
        return out, err

    def commit(self, model, T_old: np.ndarray, h: float) -> None:
        self.h_prev = float(h)
