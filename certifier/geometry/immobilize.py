"""Can point contacts on a few facets immobilise the object? Precomputed tables for the MIPs.

Two notions, both first order and frictionless:

* **translational** immobility: the contact normals positively span the plane, so no translation
  ``d`` satisfies ``n_i . d <= 0`` for every contact (the free translations are ``{0}``). Contact
  normals are facet constants and rotation preserves positive spanning, so this depends only on
  which facets are touched.
* **first-order form closure** in SE(2): the contact wrenches ``w_i = (n_i, p_i x n_i)`` positively
  span R^3. This depends on where on the facets the contacts are; the table records the facet sets
  on which *some* choice of contact points achieves it, found by the exact LP relaxation below and
  confirmed by an explicit witness checked with :func:`is_form_closure`.

A vertex point (concave corner) is one point contact carrying both adjacent normals, i.e. two wrench
rows at the same point. The sign of the normals does not matter: a set positively spans a space
exactly when its negation does.

Existence test for form closure on a facet set (one wrench "slot" per normal): along facet ``j`` the
torque ``tau_j = p_j x n_j`` is affine in the contact parameter, so it ranges over an interval
``[a_j, b_j]``. Form closure holds for some choice iff there are ``lambda > 0`` and ``tau`` in the
intervals with ``sum lambda_j n_j = 0``, ``sum lambda_j tau_j = 0`` and the wrenches of rank 3. With
``mu_j = lambda_j tau_j`` the first part is the LP ``lambda_j a_j <= mu_j <= lambda_j b_j`` (exact,
necessary). For the rank, ``tau`` must avoid the 2-D subspace of torque vectors whose normal lines
all meet in one point; for the LP's ``lambda`` we maximise and minimise the components of ``tau`` in
the orthogonal complement of that subspace. A set is listed only when a witness is found and
independently confirmed, so the table is conservative.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from tqdm import tqdm

from certifier.geometry.facets import Facet, _facets_cached
from certifier.geometry.shape import Shape
from certifier.lp import solve_lp

#: Tolerance of the positive-span tests (radians for the plane, LP margin for R^3).
SPAN_TOL = 1e-9
#: Number of alternative force-balance solutions tried before giving up on a rank-3 witness.
FC_WITNESS_TRIES = 3
#: Tables with at least this many candidate sets show a progress bar.
TQDM_MIN_SETS = 5000


def _as_normals(normals: np.ndarray, what: str = "normals") -> np.ndarray:
    arr = np.asarray(normals, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{what}: expected a (k, 2) array, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what}: non-finite entries")
    norms = np.linalg.norm(arr, axis=1)
    if np.any(norms <= 1e-12):
        raise ValueError(f"{what}: zero-length normal vector")
    return arr / norms[:, None]


def positively_spans_plane(normals: np.ndarray, tol: float = SPAN_TOL) -> bool:
    """Whether the (k, 2) vectors positively span R^2 (every direction is a non-negative combination).

    Equivalent to: the largest angular gap between consecutive directions is smaller than pi (by more
    than ``tol`` radians). Needs at least three vectors.
    """
    n = _as_normals(normals)
    if len(n) < 3:
        return False
    ang = np.sort(np.arctan2(n[:, 1], n[:, 0]))
    gaps = np.diff(np.concatenate([ang, [ang[0] + 2 * math.pi]]))
    return bool(gaps.max() < math.pi - tol)


def wrench_matrix(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """The 3 x k matrix of contact wrenches ``(n_x, n_y, p x n)`` for points and unit normals."""
    p = np.asarray(points, dtype=float)
    n = _as_normals(normals)
    if p.shape != n.shape:
        raise ValueError(f"points {p.shape} and normals {n.shape} must both be (k, 2)")
    torque = p[:, 0] * n[:, 1] - p[:, 1] * n[:, 0]
    return np.vstack([n[:, 0], n[:, 1], torque])


def _balance_margin(W: np.ndarray) -> float:
    """max t s.t. W @ lam = 0, t <= lam <= 1 (the LP of strictly positive balance); -1 if infeasible."""
    k = W.shape[1]
    # variables: lam (k), t
    c = np.zeros(k + 1)
    c[-1] = -1.0
    A = np.vstack([np.hstack([W, np.zeros((W.shape[0], 1))]),
                   np.hstack([-np.eye(k), np.ones((k, 1))])])  # W lam = 0; t - lam <= 0
    lo = np.concatenate([np.zeros(W.shape[0]), np.full(k, -np.inf)])
    hi = np.zeros(W.shape[0] + k)
    res = solve_lp(c, A, lo, hi, np.concatenate([np.zeros(k), [-np.inf]]), np.ones(k + 1))
    return -res[1] if res is not None else -1.0


def positively_spans_r3(W: np.ndarray, tol: float = SPAN_TOL) -> bool:
    """Whether the columns of the 3 x k matrix ``W`` positively span R^3 (exact, no LP).

    A rank-3 set fails to span positively iff some closed half-space ``{x : c . x <= 0}`` holds all
    columns; such a ``c`` can be taken orthogonal to two independent columns (an extreme ray of the
    polar cone), so it suffices to test the cross products of all column pairs. Columns are
    normalised first; ``tol`` is the margin on the normalised products.
    """
    W = np.asarray(W, dtype=float)
    k = W.shape[1]
    if k < 4:
        return False
    U = W / np.linalg.norm(W, axis=0)
    if np.linalg.svd(U, compute_uv=False)[-1] <= tol:
        return False
    ii, jj = np.triu_indices(k, 1)
    c = np.cross(U[:, ii].T, U[:, jj].T)
    norms = np.linalg.norm(c, axis=1)
    c = c[norms > 1e-9]
    c /= np.linalg.norm(c, axis=1)[:, None]
    dots = c @ U
    return bool(np.all(dots.max(axis=1) > tol) and np.all(dots.min(axis=1) < -tol))


def is_form_closure(points: np.ndarray, normals: np.ndarray, tol: float = SPAN_TOL) -> bool:
    """First-order form closure: whether the contact wrenches positively span R^3.

    ``points`` and ``normals`` are (k, 2) (body frame, any consistent sign of the normals). Torques
    are scaled by the largest point distance (positive scaling keeps positive spanning), then the
    test is: rank 3 (smallest singular value > ``tol``) and a strictly positive balancing combination
    (LP margin > ``tol``). Needs at least four contacts.
    """
    W = wrench_matrix(points, normals)
    if W.shape[1] < 4:
        return False
    scale = max(float(np.abs(np.asarray(points, dtype=float)).max()), 1e-12)
    W = W.copy()
    W[2] /= scale
    if np.linalg.svd(W, compute_uv=False)[-1] <= tol:
        return False
    return _balance_margin(W) > tol


# ------------------------------------------------------------------------------------------------
# existence of form-closure contact points on a facet multiset


@dataclass(frozen=True)
class _Slot:
    normal: np.ndarray
    p0: np.ndarray  # contact point at rho = 0 (of the allowed range)
    p1: np.ndarray  # contact point at rho = 1


def _slots(fs: tuple[Facet, ...], ids: tuple[int, ...], rho_margin: float) -> list[_Slot]:
    out = []
    for i in ids:
        f = fs[i]
        if f.is_vertex_point:
            out.extend(_Slot(n, f.start, f.start) for n in f.normals)
        else:
            a = f.point(rho_margin)
            b = f.point(1.0 - rho_margin)
            out.append(_Slot(f.normal, a, b))
    return out


def _torque(p: np.ndarray, n: np.ndarray) -> float:
    return float(p[0] * n[1] - p[1] * n[0])


def form_closure_witness(shape: Shape, facet_ids: tuple[int, ...], rho_margin: float = 0.0,
                         seed: int = 0) -> np.ndarray | None:
    """Contact points (one per entry of ``facet_ids``) that are first-order form closure, or None.

    ``facet_ids`` index ``facets(shape)``; an index may repeat (two contacts on one facet). Contacts
    on an edge are restricted to ``rho`` in ``[rho_margin, 1 - rho_margin]``. The returned points
    (k, 2), body frame, have been checked with :func:`is_form_closure`; None means the exact LP
    relaxation is infeasible or no rank-3 witness was found (see the module docstring).
    """
    return _witness_cached(shape, tuple(int(i) for i in facet_ids), float(rho_margin), int(seed))


@lru_cache(maxsize=65536)
def _witness_cached(shape: Shape, ids: tuple[int, ...], rho_margin: float, seed: int) -> np.ndarray | None:
    fs = _facets_cached(shape)
    for i in ids:
        if not 0 <= i < len(fs):
            raise ValueError(f"facet index {i} out of range for {shape.name} ({len(fs)} facets)")
    if not 0.0 <= rho_margin < 0.5:
        raise ValueError(f"rho_margin must lie in [0, 0.5), got {rho_margin}")
    slots = _slots(fs, ids, rho_margin)
    m = len(slots)
    if m < 4:
        return None
    normals = np.array([s.normal for s in slots])
    if not positively_spans_plane(normals):
        return None
    scale = max(shape.circumradius, 1e-12)
    t0 = np.array([_torque(s.p0, s.normal) for s in slots]) / scale
    t1 = np.array([_torque(s.p1, s.normal) for s in slots]) / scale
    lo, hi = np.minimum(t0, t1), np.maximum(t0, t1)
    rng = np.random.default_rng(seed)
    # orthogonal complement of the "concurrent normal lines" torque subspace span{(n_y), (-n_x)}
    basis = np.vstack([normals[:, 1], -normals[:, 0]])
    _, sv, vt = np.linalg.svd(basis)
    complement = vt[2:]
    for attempt in range(FC_WITNESS_TRIES):
        lam = _balanced_lambda(normals, lo, hi, None if attempt == 0 else rng.normal(size=m))
        if lam is None:
            return None
        tau = _rank_witness(lam, lo, hi, complement, rng)
        if tau is None:
            continue
        points = []
        slot_i = 0
        for i in ids:
            f = fs[i]
            if f.is_vertex_point:
                points.append(f.start.copy())
                slot_i += 2
                continue
            s = slots[slot_i]
            span = t1[slot_i] - t0[slot_i]
            r = 0.5 if abs(span) < 1e-15 else float(np.clip((tau[slot_i] - t0[slot_i]) / span, 0.0, 1.0))
            points.append(s.p0 + r * (s.p1 - s.p0))
            slot_i += 1
        pts = np.array(points)
        rows_p = np.repeat(pts, [2 if fs[i].is_vertex_point else 1 for i in ids], axis=0)
        W = wrench_matrix(rows_p, normals)
        W[2] /= scale
        if positively_spans_r3(W):
            pts.setflags(write=False)
            return pts
    return None


def _balanced_lambda(normals: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                     direction: np.ndarray | None) -> np.ndarray | None:
    """A strictly positive force balance admitting a torque balance within the intervals, or None.

    Variables (lam, mu, t): maximise t (then a small random tie-break) subject to
    ``sum lam n = 0``, ``sum mu = 0``, ``lam lo <= mu <= lam hi``, ``t <= lam <= 1``.
    """
    m = len(normals)
    nv = 2 * m + 1
    c = np.zeros(nv)
    c[-1] = -1.0
    if direction is not None:
        c[:m] = 1e-3 * direction / np.linalg.norm(direction)
    A = np.zeros((3 + 3 * m, nv))
    A[0, :m] = normals[:, 0]
    A[1, :m] = normals[:, 1]
    A[2, m:2 * m] = 1.0
    for j in range(m):
        A[3 + j, j], A[3 + j, m + j] = lo[j], -1.0                # lam lo - mu <= 0
        A[3 + m + j, j], A[3 + m + j, m + j] = -hi[j], 1.0        # mu - lam hi <= 0
        A[3 + 2 * m + j, j], A[3 + 2 * m + j, -1] = -1.0, 1.0    # t - lam <= 0
    row_lo = np.concatenate([np.zeros(3), np.full(3 * m, -np.inf)])
    row_hi = np.zeros(3 + 3 * m)
    lb = np.concatenate([np.zeros(m), np.full(m, -np.inf), [-np.inf]])
    ub = np.concatenate([np.ones(m), np.full(m, np.inf), [1.0]])
    res = solve_lp(c, A, row_lo, row_hi, lb, ub)
    if res is None or res[0][-1] <= SPAN_TOL:
        return None
    return res[0][:m]


def _rank_witness(lam: np.ndarray, lo: np.ndarray, hi: np.ndarray, complement: np.ndarray,
                  rng: np.random.Generator) -> np.ndarray | None:
    """Torques in the intervals balancing ``lam`` whose normal lines are not concurrent, or None.

    Maximises and minimises ``u . tau`` for a random ``u`` in the complement of the concurrent-lines
    subspace: for almost every ``u`` both optima vanish only if no such torque vector exists.
    """
    u = rng.normal(size=len(complement)) @ complement
    u /= np.linalg.norm(u)
    best, best_val = None, 0.0
    for sign in (1.0, -1.0):
        res = solve_lp(-sign * u, lam[None, :], np.zeros(1), np.zeros(1), lo, hi)
        if res is not None and -res[1] > best_val:
            best, best_val = res[0], -res[1]
        if best_val > 1e-6:
            break
    if best is None or best_val <= 1e-9:
        return None
    # step back towards the interval centres (keeping the balance) to stay clear of the boundary
    centre = 0.5 * (lo + hi)
    centre -= lam * (lam @ centre) / (lam @ lam)
    if np.all(centre >= lo - 1e-15) and np.all(centre <= hi + 1e-15):
        cand = 0.5 * (best + centre)
        if np.abs(complement @ cand).max() > 1e-9:
            return cand
    return best


# ------------------------------------------------------------------------------------------------
# tables


@dataclass(frozen=True)
class ImmobilizationTable:
    """Facet sets (sorted index tuples into ``facets(shape)``, sizes 2..max_size) by immobility kind.

    ``translational``: distinct facets whose normals positively span R^2. ``antipodal``: distinct
    facets containing an antipodal pair (the thesis' weaker pinch rule). ``form_closure``: distinct
    facets on which some choice of contact points is first-order form closure.
    ``form_closure_repeated``: the same for multisets with a repeated edge (two or more contacts on
    one edge), e.g. a triangle needs one; vertex points are never repeated (same point, same
    wrenches). Every listed form-closure set has a confirmed witness (:func:`form_closure_witness`).
    A superset of a listed set is listed too (sets are not minimal).
    """

    translational: tuple[tuple[int, ...], ...]
    antipodal: tuple[tuple[int, ...], ...]
    form_closure: tuple[tuple[int, ...], ...]
    form_closure_repeated: tuple[tuple[int, ...], ...] = ()
    max_size: int = 4
    rho_margin: float = 0.0

    def minimal(self, kind: str) -> tuple[tuple[int, ...], ...]:
        """The sets of table ``kind`` with no proper sub-multiset in the same table (or, for
        ``form_closure_repeated``, in either form-closure table)."""
        kinds = ("translational", "antipodal", "form_closure", "form_closure_repeated")
        if kind not in kinds:
            raise ValueError(f"unknown immobilisation table {kind!r}; expected one of {', '.join(kinds)}")
        pool = set(getattr(self, kind))
        if kind.startswith("form_closure"):
            pool = set(self.form_closure) | set(self.form_closure_repeated)
        return tuple(s for s in getattr(self, kind) if not any(_is_sub_multiset(t, s) for t in pool))


def _set_normals(fs: tuple[Facet, ...], ids: tuple[int, ...]) -> np.ndarray:
    return np.array([n for i in ids for n in fs[i].normals])


def immobilization_table(shape: Shape, max_size: int = 4, rho_margin: float = 0.0) -> ImmobilizationTable:
    """The translational, antipodal and form-closure facet-set tables of ``shape`` (cached).

    Sets have 2..``max_size`` members. A superset of a form-closure set is form closure (adding
    contacts keeps positive spanning), so it is listed without a new LP.
    """
    if not isinstance(max_size, int) or max_size < 2:
        raise ValueError(f"max_size must be an integer >= 2, got {max_size!r}")
    return _table_cached(shape, max_size, float(rho_margin))


@lru_cache(maxsize=64)
def _table_cached(shape: Shape, max_size: int, rho_margin: float) -> ImmobilizationTable:
    from certifier.geometry.facets import contact_relations

    fs = _facets_cached(shape)
    anti_pairs = contact_relations(shape).antipodal
    L = len(fs)
    trans, anti, fc, fc_rep = [], [], [], []
    fc_found: set[tuple[int, ...]] = set()
    total = sum(math.comb(L + size - 1, size) for size in range(2, max_size + 1))
    multisets = itertools.chain.from_iterable(
        itertools.combinations_with_replacement(range(L), size) for size in range(2, max_size + 1))
    for ids in tqdm(multisets, total=total, desc=f"immobilisation table {shape.name}", unit="set",
                    disable=total < TQDM_MIN_SETS, leave=False):
        size = len(ids)
        if any(fs[i].is_vertex_point and ids.count(i) > 1 for i in set(ids)):
            continue  # a second contact at the same corner point adds nothing
        distinct = len(set(ids)) == size
        if distinct:
            if positively_spans_plane(_set_normals(fs, ids)):
                trans.append(ids)
            if any((a, b) in anti_pairs for a, b in itertools.combinations(ids, 2)):
                anti.append(ids)
        if _contains_found(ids, fc_found) or form_closure_witness(shape, ids, rho_margin) is not None:
            fc_found.add(ids)
            (fc if distinct else fc_rep).append(ids)
    return ImmobilizationTable(translational=tuple(trans), antipodal=tuple(anti), form_closure=tuple(fc),
                               form_closure_repeated=tuple(fc_rep), max_size=max_size, rho_margin=rho_margin)


def _is_sub_multiset(small: tuple[int, ...], big: tuple[int, ...]) -> bool:
    """Whether ``small`` is a proper sub-multiset of ``big`` (both sorted tuples)."""
    if len(small) >= len(big):
        return False
    rest = list(big)
    for x in small:
        if x not in rest:
            return False
        rest.remove(x)
    return True


def _contains_found(ids: tuple[int, ...], found: set[tuple[int, ...]]) -> bool:
    """Whether a sub-multiset of ``ids`` with one element fewer is already known form closure."""
    for k in range(len(ids)):
        if ids[:k] + ids[k + 1:] in found:
            return True
    return False
