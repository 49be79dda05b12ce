r"""Positive stencils on several materials (:class:`fossph.operators.positive.PositiveConduction`
with a :class:`fossph.materials.MaterialConductivity`).

Every row of the operator is made of *parts*, one per side of the particle. A part of material
``s`` takes its candidates among the particles of ``s`` and the interface particles bordering
``s`` (and, across a material boundary that carries no interface particles, the particles of the
other material, with the harmonic-mean pair conductivity of Cleary & Monaghan: a smeared, first
order boundary), and solves the moment conditions with material ``s``'s own shape ``Khat_s``:

* an ordinary particle has one part;
* a shared (perfect-contact) interface particle has two one-sided parts, each with the interface as
  a flux column (outward normal ``n`` for side a, ``-n`` for side b), exactly like a wall column:
  ``L_s = sum_j w_j k_s (T_j - T_i) = div(k grad T)_s + w_s q.n_s``. The flux balance
  ``q.n_a + q.n_b = 0`` eliminates the unknown interface flux:
  ``L = (L_a / w_a + L_b / w_b) / (1 / w_a + 1 / w_b)``, with the heat capacity (and any source)
  combined with the same weights (:meth:`MaterialRows.side_mean`);
* a twinned interface particle (imperfect contact, conductance ``h_c``) is a wall particle of its
  own side with the flux ``q.n = h_c (T_self - T_twin)``: ``-w h_c`` on the diagonal, ``+w h_c`` on
  its twin.

Off-diagonal weights stay ``>= 0`` and row sums ``<= 0``: the M-matrix property and the
Gershgorin step bound of the one-material operator hold (docs/method.md, materials and interfaces).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from . import _positive_kernels as _pk

#: offsets below this many local spacings are one position (the two copies of a twinned point)
COINCIDENT = 1e-9


def _at(x: np.ndarray, i: int) -> str:
    return f"particle {i} at (" + ", ".join(f"{c:.6g}" for c in x[i]) + ")"


class MaterialRows:
    """The parts of every row of a several-material positive operator, their stencils and the
    assembled weights (see the module docstring). Built by :class:`PositiveConduction`."""

    def __init__(self, op: Any, geometry: Any):
        # the positive operator's candidate search, wall normals, widening radii and conductivity shape
        # (``geometry``: passed in, so that this module does not import the operator's)
        _candidates, _wall_normals = geometry.candidates, geometry.wall_normals
        WIDER, conductivity_shape = geometry.wider, geometry.conductivity_shape

        mc = op.conductivity
        p = op.particles
        n, dim = p.n, p.dim
        x = np.ascontiguousarray(p.x, dtype=float)
        s = np.ascontiguousarray(p.spacing, dtype=float)
        if mc.material_id.size != n:
            raise InputError(f"materials: scheme 'positive' got materials for {mc.material_id.size} particles on a set "
                             f"of {n} (resolve the materials on the particle set the operator is built on)")
        self.n, self.mc = n, mc
        self.mid = mid = np.asarray(mc.material_id, dtype=np.int64)
        nmat = len(mc.parts)
        self.khats = []
        for m, part in enumerate(mc.parts):
            kh = conductivity_shape(part, dim)
            if kh is None:
                raise InputError(f"materials.{mc.names[m]}.k: scheme 'positive' with several materials needs "
                                 "per-axis conductivity ratios that do not depend on T")
            self.khats.append(np.ascontiguousarray(kh))
        # -- the parts: part i is particle i's own (side a at a shared interface particle); the side-b
        # parts of shared interface particles follow
        resolved = np.zeros((nmat, nmat), dtype=bool)
        pmat = mid.copy()
        other = np.full(n, -1, dtype=np.int64)  # side b of a shared interface particle
        inrm = np.zeros((n, dim))
        has_iface = np.zeros(n, dtype=bool)
        twin = np.full(n, -1, dtype=np.int64)
        hc = np.zeros(n)
        for f in mc.interfaces:
            if f.a == f.b:
                if f.h_c is not None:
                    raise InputError(f"interfaces.{f.name}: scheme 'positive' needs two materials either side of a "
                                     "contact conductance (give the sides materials of their own; equal properties "
                                     "are allowed)")
                continue
            resolved[f.a, f.b] = resolved[f.b, f.a] = True
            face = f.face
            copies = [(face.index, f.a, face.normal)]
            if face.twin is not None:
                copies.append((face.twin, f.b, -face.normal))
            for idx, side, nrm in copies:
                again = idx[has_iface[idx]]
                if again.size:
                    raise InputError(f"interfaces.{f.name}: {_at(x, int(again[0]))} lies on two interfaces; scheme "
                                     "'positive' resolves one interface per particle")
                has_iface[idx] = True
                pmat[idx] = side
                inrm[idx] = nrm
            if face.twin is None:
                other[face.index] = f.b
            else:
                twin[face.index], twin[face.twin] = face.twin, face.index
                hc[face.index] = hc[face.twin] = float(f.h_c)
        shared = np.flatnonzero(other >= 0)
        self.shared = shared
        P = n + shared.size
        prow = np.concatenate([np.arange(n, dtype=np.int64), shared])
        pmat = np.concatenate([pmat, other[shared]])
        pnrm = np.concatenate([inrm, -inrm[shared]])
        piface = np.concatenate([has_iface, np.ones(shared.size, dtype=bool)])
        self.prow, self.pmat = prow, pmat
        self.resolved, self.other = resolved, other

        # -- candidates of each part: the particle's, filtered by side
        indptr, indices = _candidates(p, op.radius)
        cnt = np.diff(indptr)[prow]
        rep = np.repeat(np.arange(P, dtype=np.int64), cnt)
        first = np.concatenate([[0], np.cumsum(cnt)[:-1]]).astype(np.int64)
        flat = np.arange(rep.size, dtype=np.int64) - np.repeat(first, cnt) + np.repeat(indptr[prow], cnt)
        cand = np.asarray(indices[flat], dtype=np.int64)
        keep, smeared = self._allowed(pmat[rep], prow[rep], cand, x, s)
        rep, cand, smeared = rep[keep], cand[keep], smeared[keep]
        cindptr = np.zeros(P + 1, dtype=np.int64)
        np.cumsum(np.bincount(rep, minlength=P), out=cindptr[1:])
        cindices = np.ascontiguousarray(cand.astype(indices.dtype))

        # -- flux columns: the particle's flux-type walls, then the interface (one per part at most)
        nptr, nrm, order = _wall_normals(p, op.boundaries)
        bcnt = np.diff(nptr)[prow]
        tot = bcnt + piface
        pnptr = np.zeros(P + 1, dtype=np.int64)
        np.cumsum(tot, out=pnptr[1:])
        q = int(pnptr[-1])
        pnrm_all = np.zeros((q, dim))
        bentry = np.full(q, -1, dtype=np.int64)  # the wall entry (owner-sorted) of a column, -1: interface
        erep = np.repeat(np.arange(P, dtype=np.int64), bcnt)
        bfirst = np.concatenate([[0], np.cumsum(bcnt)[:-1]]).astype(np.int64)
        within = np.arange(erep.size, dtype=np.int64) - np.repeat(bfirst, bcnt)
        src = np.repeat(nptr[prow], bcnt) + within
        dst = pnptr[erep] + within
        pnrm_all[dst] = nrm[src]
        bentry[dst] = src
        icol = np.full(P, -1, dtype=np.int64)
        icol[piface] = pnptr[1:][piface] - 1
        pnrm_all[icol[piface]] = pnrm[piface]
        pnrm_all = np.ascontiguousarray(pnrm_all)

        # -- the stencils, material by material (each with its own Khat)
        xa = np.ascontiguousarray(x[prow])
        sa = np.ascontiguousarray(s[prow])
        geo = (xa, sa, pnptr, pnrm_all)
        built = np.zeros(n, dtype=bool)
        built[op.rows] = True
        data = np.zeros(cindices.size)
        wn = np.zeros(q)
        status = np.full(P, _pk.SKIPPED, dtype=np.int64)
        classes = 0
        for m in range(nmat):
            rows_m = np.flatnonzero(built[prow] & (pmat == m))
            classes += op._solve_rows(self.khats[m], geo, cindptr, cindices, rows_m, data, wn, status)
        parts = np.flatnonzero(built[prow])
        failed = parts[status[parts] != _pk.OK]
        extra = self._widen(op, failed, geo, x, s, wn, status, WIDER)

        # -- combination factors of the two sides of shared interface particles (the flux balance)
        f = np.ones(P)
        if shared.size:
            wa = wn[icol[shared]]
            wb = wn[icol[n + np.arange(shared.size)]]
            tot_w = wa + wb
            ok = tot_w > 0.0
            f[shared] = np.where(ok, wb / np.where(ok, tot_w, 1.0), 0.5)
            f[n:] = np.where(ok, wa / np.where(ok, tot_w, 1.0), 0.5)
        self.f = f

        # -- pairs: (row, column, weight, k indices of either end, harmonic?)
        prep = np.repeat(np.arange(P, dtype=np.int64), np.diff(cindptr))
        pr, pc, pw, ph = [prep], [np.asarray(cindices, dtype=np.int64)], [data], [smeared]
        keep_part = built[prow].copy()
        keep_part[failed] = False
        sel = keep_part[prep]
        pr[0], pc[0], pw[0], ph[0] = prep[sel], pc[0][sel], data[sel], smeared[sel]
        for part, (cj, wj, sm) in extra.items():
            pr.append(np.full(cj.size, part, dtype=np.int64))
            pc.append(cj)
            pw.append(wj)
            ph.append(sm)
        part_of = np.concatenate(pr)
        col = np.concatenate(pc)
        w = np.concatenate(pw)
        harm = np.concatenate(ph)
        nz = w != 0.0
        part_of, col, w, harm = part_of[nz], col[nz], w[nz], harm[nz]
        row = prow[part_of]
        w = f[part_of] * w / s[row] ** 2
        # the conductivity of each end: the particle's own material, or (a shared interface particle
        # seen from its other side) a value of its other material, evaluated apart
        mat = pmat[part_of]
        ext_i = mid[row] != mat
        ext_j = (mid[col] != mat) & ~harm
        ext_keys = np.unique(np.concatenate([row[ext_i] * nmat + mat[ext_i], col[ext_j] * nmat + mat[ext_j]]))
        self.ext_x, self.ext_m = ext_keys // nmat, ext_keys % nmat
        ki = row.copy()
        kj = col.copy()
        ki[ext_i] = n + np.searchsorted(ext_keys, row[ext_i] * nmat + mat[ext_i])
        kj[ext_j] = n + np.searchsorted(ext_keys, col[ext_j] * nmat + mat[ext_j])
        self.row, self.col, self.w, self.harm, self.ki, self.kj = row, col, w, harm, ki, kj

        # -- wall weights (group-major order of BoundarySet.coefficients), summed over the parts
        wall_sorted = np.zeros(nrm.shape[0])
        isb = bentry >= 0
        colpart = np.repeat(np.arange(P, dtype=np.int64), tot)
        np.add.at(wall_sorted, bentry[isb], f[colpart[isb]] * wn[isb] / sa[colpart[isb]])
        owner = np.repeat(np.arange(n, dtype=np.int64), np.diff(nptr))
        self.wall_rows = np.empty(owner.size, dtype=np.int64)
        self.wall_rows[order] = owner
        self.wall_w = np.empty(owner.size)
        self.wall_w[order] = wall_sorted
        self.wall_w = np.where(built[self.wall_rows], self.wall_w, 0.0)
        # -- the contact coupling of twinned copies
        tw = np.flatnonzero(built & (twin >= 0))
        self.tw_rows, self.tw_cols = tw, twin[tw]
        self.tw_w = wn[icol[tw]] / s[tw] * hc[tw]

        hopeless = parts[status[parts] == _pk.INFEASIBLE]
        fallback = np.unique(prow[parts[status[parts] == _pk.FALLBACK]])
        self.hopeless = np.unique(prow[hopeless])
        nnz = np.bincount(row, minlength=n)[op.rows] + 1 if op.rows.size else np.zeros(0)
        self.stats: dict[str, Any] = {
            "rows": int(op.rows.size),
            "classes": int(classes),
            "tables": nmat,
            "nnz_per_row": float(nnz.mean()) if nnz.size else 0.0,
            "nnz_max": int(nnz.max()) if nnz.size else 0,
            "radius": op.radius,
            "widened": int(failed.size - np.count_nonzero(status[failed] == _pk.FALLBACK)),
            "fallback": fallback,
            "negative_weights": int(np.count_nonzero(self.w < 0.0) + np.count_nonzero(self.wall_w < 0.0)
                                    + np.count_nonzero(self.tw_w < 0.0)),
            "materials": nmat,
            "interface_rows": int(np.count_nonzero(built[shared])),
            "twinned_rows": int(tw.size),
            "smeared_pairs": int(np.count_nonzero(harm)),
        }

    # -- candidates ---------------------------------------------------------------------------
    def _allowed(self, mat: np.ndarray, i: np.ndarray, j: np.ndarray, x: np.ndarray, s: np.ndarray):
        """(keep, smeared) per candidate ``j`` of a part of material ``mat`` of particle ``i``: the
        particles of that side and the interface particles bordering it; across a material boundary
        without interface particles the other material too (smeared); never a coincident particle."""
        mid, other, res = self.mid, self.other, self.resolved
        oj = other[j]
        same = (mid[j] == mat) | (oj == mat)
        blocked = res[mat, mid[j]] | ((oj >= 0) & res[mat, np.maximum(oj, 0)])
        smeared = ~same & ~blocked
        apart = np.any(np.abs(x[j] - x[i]) > COINCIDENT * s[i][:, None], axis=1)
        return (same | smeared) & apart, smeared

    def _widen(self, op: Any, failed: np.ndarray, geo: tuple, x: np.ndarray, s: np.ndarray, wn: np.ndarray,
               status: np.ndarray, wider: tuple[float, ...]) -> dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Stencils of the parts ``failed`` over wider candidate sets (least squares at the widest
        radius where one still has none: reported)."""
        xa, sa, pnptr, pnrm = geo
        extra: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        if failed.size == 0:
            return extra
        from scipy.spatial import cKDTree

        tree = cKDTree(x)
        for k, rad in enumerate(wider):
            last = k == len(wider) - 1
            still = []
            for part in failed:
                i = int(self.prow[part])
                cand = np.asarray(tree.query_ball_point(x[i], rad * s[i]), dtype=np.int64)
                cand = np.sort(cand[cand != i])
                keep, sm = self._allowed(np.full(cand.size, self.pmat[part]), np.full(cand.size, i), cand, x, s)
                cand, sm = cand[keep], sm[keep]
                nr = np.ascontiguousarray(pnrm[pnptr[part]:pnptr[part + 1]])
                w = np.empty(cand.size + nr.shape[0])
                st = _pk.stencil(xa, sa, int(part), cand, nr, self.khats[self.pmat[part]], op.decay, w, last)
                if st == _pk.INFEASIBLE and not last:
                    still.append(part)
                    continue
                status[part] = st
                extra[int(part)] = (cand, w[:cand.size].copy(), sm)
                wn[pnptr[part]:pnptr[part + 1]] = w[cand.size:]
            failed = np.asarray(still, dtype=np.int64)
            if failed.size == 0:
                break
        return extra

    # -- conductivities -----------------------------------------------------------------------
    def _ext_values(self, T: np.ndarray | None, kref: np.ndarray, derivative: bool = False) -> np.ndarray:
        """k (first axis) of material ``ext_m`` at the particles ``ext_x`` (their other side): constant,
        at T (or its derivative in T), or without T the largest value ``kref`` gives that material."""
        out = np.empty(self.ext_x.size)
        for m, part in enumerate(self.mc.parts):
            sel = self.ext_m == m
            if not np.any(sel):
                continue
            if part.is_constant:
                out[sel] = 0.0 if derivative else float(np.atleast_1d(part.constant)[0])
            elif T is None:
                members = self.mc.members[m]
                out[sel] = float(np.max(kref[members])) if members.size else part.maximum(0.0, 0.0)[0]
            else:
                Ti = np.asarray(T, dtype=float)[self.ext_x[sel]]
                if derivative:
                    dT = 1e-6 * (1.0 + np.abs(Ti))
                    out[sel] = (part.values(Ti + dT)[:, 0] - part.values(Ti - dT)[:, 0]) / (2.0 * dT)
                else:
                    out[sel] = part.values(Ti)[:, 0]
        return out

    def pair_k(self, kref: np.ndarray, T: np.ndarray | None):
        """Pair conductivities (nnz,) and the ends' values ``(k_i, k_j)``."""
        kall = np.concatenate([kref, self._ext_values(T, kref)])
        ki, kj = kall[self.ki], kall[self.kj]
        kap = np.where(self.harm, 2.0 * ki * kj / np.where(self.harm, ki + kj, 1.0), 0.5 * (ki + kj))
        return kap, ki, kj

    def side_mean(self, values) -> np.ndarray:
        """(n,) per particle its own material's value of ``values`` (one number or (n,) array per
        material); at a shared interface particle the mean of its two sides with the weights of its
        row, ``(v_a / w_a + v_b / w_b) / (1 / w_a + 1 / w_b)``: the heat capacity (:meth:`capacity`)
        or a source that jumps across the interface."""
        V = np.stack([np.broadcast_to(np.asarray(v, dtype=float), (self.n,)) for v in values])
        out = V[self.mid, np.arange(self.n)]
        sh = self.shared
        if sh.size:
            out[sh] = self.f[sh] * V[self.pmat[sh], sh] + self.f[self.n:] * V[self.pmat[self.n:], sh]
        return out

    # -- the operator -------------------------------------------------------------------------
    def walls(self, op, t: float, T: np.ndarray | None, homogeneous: bool) -> np.ndarray:
        out = np.zeros(self.n)
        if self.wall_w.size:
            alpha, beta = op._wall_coefficients(t, None if homogeneous else T)
            v = beta * T[self.wall_rows] if T is not None else beta
            if not homogeneous:
                v = v + alpha
            out = np.bincount(self.wall_rows, weights=self.wall_w * v, minlength=self.n)
        return out

    def apply(self, op, T: np.ndarray, kref: np.ndarray, t: float, homogeneous: bool) -> np.ndarray:
        kap, _, _ = self.pair_k(kref, T)
        out = np.bincount(self.row, weights=self.w * kap * (T[self.col] - T[self.row]), minlength=self.n)
        if self.tw_rows.size:
            out += np.bincount(self.tw_rows, weights=self.tw_w * (T[self.tw_cols] - T[self.tw_rows]),
                               minlength=self.n)
        return out - self.walls(op, t, T, homogeneous)

    def _assemble(self, off: np.ndarray, diag: np.ndarray) -> sp.csr_matrix:
        n = self.n
        rows = np.concatenate([self.row, self.tw_rows, np.arange(n)])
        cols = np.concatenate([self.col, self.tw_cols, np.arange(n)])
        vals = np.concatenate([off, self.tw_w, diag - np.bincount(self.tw_rows, weights=self.tw_w, minlength=n)])
        L = sp.csr_matrix((vals, (rows, cols)), shape=(n, n))
        L.sum_duplicates()
        L.sort_indices()
        return L

    def matrix(self, op, kref: np.ndarray, t: float) -> sp.csr_matrix:
        kap, _, _ = self.pair_k(kref, None)
        off = self.w * kap
        diag = -np.bincount(self.row, weights=off, minlength=self.n)
        if self.wall_w.size:
            _, beta = op._wall_coefficients(t)
            diag -= np.bincount(self.wall_rows, weights=self.wall_w * beta, minlength=self.n)
        return self._assemble(off, diag)

    def jacobian(self, op, T: np.ndarray, kref: np.ndarray, dref: np.ndarray, t: float) -> sp.csr_matrix:
        kap, ki, kj = self.pair_k(kref, T)
        dall = np.concatenate([dref, self._ext_values(T, kref, derivative=True)])
        di, dj = dall[self.ki], dall[self.kj]
        s2 = np.where(self.harm, (ki + kj) ** 2, 1.0)
        ci = np.where(self.harm, 2.0 * kj * kj / s2, 0.5)  # d kap / d k_i
        cj = np.where(self.harm, 2.0 * ki * ki / s2, 0.5)
        dT = T[self.col] - T[self.row]
        off = self.w * (kap + cj * dj * dT)
        diag = np.bincount(self.row, weights=self.w * (-kap + ci * di * dT), minlength=self.n)
        if self.wall_w.size:
            _, beta = op._wall_coefficients(t, T)
            diag -= np.bincount(self.wall_rows, weights=self.wall_w * beta, minlength=self.n)
        return self._assemble(off, diag)

    def diagonal_bound(self, op, kref: np.ndarray, t: float) -> np.ndarray:
        kap, _, _ = self.pair_k(kref, None)
        out = np.bincount(self.row, weights=self.w * kap, minlength=self.n)
        out += np.bincount(self.tw_rows, weights=self.tw_w, minlength=self.n)
        if self.wall_w.size:
            _, beta = op._wall_coefficients(t)
            out += np.bincount(self.wall_rows, weights=self.wall_w * np.maximum(beta, 0.0), minlength=self.n)
        return out
