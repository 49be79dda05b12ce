"""One-line descriptions of a model's direct stencils (positive, fourth-order), for the log and ``fossph check``."""

from __future__ import annotations

__all__ = ["stencil_lines", "fourth_order_text"]


def stencil_lines(model, dt_bound: bool = False) -> list[str]:
    """What the stencils of a direct scheme (positive, fourth-order) are like (none for others)."""
    op = model.conduction
    st = getattr(op, "stats", None)
    if st is None:
        return []
    if getattr(op, "name", "") == "fourth-order":
        return [fourth_order_text(st)]
    text = (f"positive: {st['nnz_per_row']:.1f} nonzeros per row (max {st['nnz_max']}), {st['classes']} distinct "
            f"stencils over {st['rows']} rows, radius {st['radius']:g} d, {st['widened']} rows widened, "
            f"{st['fallback'].size} least-squares fallback rows")
    if dt_bound and model.k.is_constant:
        a = model.diagonal_bound(model.k.constant)
        if a > 0:
            text += f"; explicit bound dt <= 1 / max(-L_ii) = {1.0 / a:.6g} (Euler, predictor-corrector)"
    lines = [text]
    if st["fallback"].size:
        lines.append("warning: " + op.fallback_text())
    return lines


def fourth_order_text(st: dict) -> str:
    """One line on the stencils of scheme "fourth-order" (from its ``stats``)."""
    parts = [f"fourth-order: {st['nnz_per_row']:.1f} nonzeros per row (max {st['nnz_max']})"]
    if st["mehrstellen_rows"]:
        parts.append(f"{st['mehrstellen_rows']} compact Mehrstellen rows (with a mass operator)")
    if st["rbf_rows"]:
        rbf = st["rbf"]
        kind = (f"PHS r^{rbf['power']} + degree-{rbf['degree']} polynomials" if rbf["method"] == "phs"
                else f"least-norm, exact for degree {rbf['degree']}")
        text = (f"{st['rbf_rows']} RBF-FD rows ({kind}, {rbf['stencil']} particles, "
                f"{rbf['hermite_rows']} with the wall flux in the stencil")
        if rbf.get("hyperviscosity"):
            text += f", hyperviscosity {rbf['hyperviscosity']:g} of order {rbf['hyper_order']}"
        parts.append(text + ")")
    return ", ".join(parts)
