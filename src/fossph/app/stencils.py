"""What a model's scheme says about its assembled operator (:meth:`ConductionOperator.describe`), for the
log and ``fossph check``."""

from __future__ import annotations

__all__ = ["stencil_lines"]


def stencil_lines(model, dt_bound: bool = False) -> list[str]:
    """The scheme's own lines on its operator (none for most schemes); ``dt_bound`` adds the explicit
    step bound of a scheme that has one (positive stencils) to the first line. A distributed model
    (whose ranks hold no serial operator) has none."""
    op = getattr(model, "conduction", None)
    lines = [] if op is None else list(op.describe())
    if not lines:
        return []
    if dt_bound and model.spec.capabilities.step_bound and model.k.is_constant:
        a = model.diagonal_bound(model.k.constant)
        if a > 0:
            lines[0] += f"; explicit bound dt <= 1 / max(-L_ii) = {1.0 / a:.6g} (Euler, predictor-corrector)"
    return lines
