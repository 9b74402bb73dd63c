"""Wrench coordinates of an articulated object: bases, Jacobians, loop constraints (docs/kinematics.md).

The coordinate part of :mod:`icr_opt.wrench` (whose docstring describes the
coordinates, the ``absolute`` and ``relative`` bases and the loops): the
bases (:class:`WrenchBasis`), the contact Jacobian's rows and the null space
of the loop constraints, from which :attr:`ArticulatedObject.dim
<icr_opt.model.ArticulatedObject.dim>` follows.  It reads only the object's
kinematic data (:class:`KinematicObject`), so :mod:`icr_opt.model` builds
on it and :mod:`icr_opt.wrench` on both.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .checks import positive_number
from .errors import InputError
from .tolerance import DEFAULT, numerical_span

__all__ = [
    "BASIS_KINDS",
    "DEFAULT_BASIS",
    "PAPER_BASIS",
    "KinematicObject",
    "WrenchBasis",
    "ancestry",
    "as_basis",
    "basis_matrix",
    "cross2",
    "loop_constraints",
    "loop_null_space",
    "resolve_basis",
    "with_torque_length",
]


class KinematicObject(Protocol):
    """What these functions read of an object (an :class:`~icr_opt.model.ArticulatedObject`)."""

    parents: np.ndarray
    anchors: np.ndarray
    axes: np.ndarray
    joint_types: tuple
    loops: tuple
    _cache: dict

    @property
    def n_links(self) -> int: ...

    @property
    def is_serial_revolute(self) -> bool: ...


#: Wrench bases: ``auto`` resolves per object (:func:`resolve_basis`).
BASIS_KINDS = ("auto", "absolute", "relative")


@dataclass(frozen=True)
class WrenchBasis:
    """Choice of coordinates for the torque part of the wrench.

    kind : ``"auto"`` (default: the paper's ``"absolute"`` where defined,
        else ``"relative"``), ``"absolute"`` or ``"relative"``.
    torque_length : rotational coordinates are divided by this length (default 1.0).
    """

    kind: str = "auto"
    torque_length: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in BASIS_KINDS:
            raise InputError(f"unknown wrench basis {self.kind!r} (choose one of {', '.join(BASIS_KINDS)})",
                             field="basis")
        positive_number(self.torque_length, "torque_length")


#: The default basis: the paper's absolute angles where defined (see :func:`resolve_basis`).
DEFAULT_BASIS = WrenchBasis()
#: Kept for callers written before ``auto``: the same default.
PAPER_BASIS = DEFAULT_BASIS


def cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """2D cross product ``a_x b_y - a_y b_x`` over the last axis."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def ancestry(parents: np.ndarray) -> np.ndarray:
    """``A[i, k]`` True when ``k`` is ``i`` or an ancestor of ``i``; shape (n, n)."""
    n = parents.shape[0]
    A = np.eye(n, dtype=bool)
    for i in range(n):
        p = parents[i]
        if p >= 0:
            A[i] |= A[p]
    return A


def resolve_basis(obj: KinematicObject, basis=DEFAULT_BASIS) -> WrenchBasis:
    """The concrete basis (``absolute`` or ``relative``) ``basis`` means on ``obj``.

    ``auto`` is ``absolute`` for objects with revolute joints only and no
    loops, ``relative`` otherwise; ``absolute`` on an object with prismatic
    joints or loops is an InputError (absolute link angles are not
    coordinates there).
    """
    if isinstance(basis, WrenchBasis):
        hit = obj._cache.get(("resolved", basis))
        if hit is not None:
            return hit
    basis = as_basis(basis)
    if basis.kind == "auto":
        resolved = WrenchBasis("absolute" if obj.is_serial_revolute else "relative", basis.torque_length)
        obj._cache[("resolved", basis)] = resolved
        return resolved
    if basis.kind == "absolute" and not obj.is_serial_revolute:
        why = "prismatic joints" if "prismatic" in obj.joint_types else "loop joints"
        raise InputError(f"the absolute basis (link angles) is not defined for an object with {why}; use 'relative'"
                         " or 'auto'", field="basis")
    obj._cache[("resolved", basis)] = basis
    return basis


def _rotational(obj: KinematicObject) -> np.ndarray:
    """Bool (n + 2,): which coordinates are rotational (θ and revolute joints)."""
    return np.array([False, False] + [t != "prismatic" for t in obj.joint_types])


def basis_matrix(obj: KinematicObject, basis=DEFAULT_BASIS) -> np.ndarray:
    """Matrix ``B`` (n+2, n+2) with ``W_basis = B @ W_jac`` for the unscaled Jacobian wrench ``W_jac``.

    Before loop reduction.  ``relative``: ``B = S`` (the ``torque_length``
    scaling of rotational rows); ``absolute``: ``B = S · (I - C)`` with
    ``C[k, c] = 1`` when link ``c``'s parent is ``k`` (torque columns).
    """
    basis = resolve_basis(obj, basis)
    n = obj.n_links
    B = np.eye(n + 2)
    if basis.kind == "absolute":
        for c, parent in enumerate(obj.parents.tolist()[1:], start=1):
            B[2 + parent, 2 + c] -= 1.0
    if basis.torque_length != 1.0:  # (x / 1.0 is x)
        B[_rotational(obj)] /= basis.torque_length
    return B


def _link_terms(obj: KinematicObject, link: int) -> tuple:
    """Per link (cached): the revolute and prismatic coordinates on its path, their anchors and axes."""
    every = obj._cache.get("link_terms")
    if every is None:  # all links at once, the first time
        anc = obj._cache.get("ancestry")
        if anc is None:
            anc = obj._cache.setdefault("ancestry", ancestry(obj.parents))
        prismatic = [t == "prismatic" for t in obj.joint_types]
        every = []
        for on_path in anc.tolist():  # links whose coordinate a force on the link drives
            rev = np.array([j for j, on in enumerate(on_path) if on and not prismatic[j]], dtype=np.intp)
            pri = np.array([j for j, on in enumerate(on_path) if on and prismatic[j]], dtype=np.intp)
            every.append((2 + rev, obj.anchors[rev], 2 + pri, obj.axes[pri].T.copy()))
        every = obj._cache.setdefault("link_terms", every)
    return every[link]


def _jacobian_wrenches(obj: KinematicObject, link: int, points: np.ndarray, forces: np.ndarray) -> np.ndarray:
    """Unscaled relative-basis wrenches ``J_link(p)ᵀ f``, before loop reduction.

    ``points`` (m, 2), ``forces`` (m, s, 2) → (m, s, n + 2).
    """
    rev_cols, rev_at, pri_cols, pri_axes = _link_terms(obj, link)
    m, s = forces.shape[:2]
    f = forces.reshape(m * s, 2)
    W = np.zeros((m * s, obj.n_links + 2))
    W[:, :2] = f
    if rev_cols.size:
        p = np.repeat(points, s, axis=0) if s > 1 else points
        ax = p[:, 0, None] - rev_at[None, :, 0]  # (m s, r): arms p - at_j
        ay = p[:, 1, None] - rev_at[None, :, 1]
        W[:, rev_cols] = ax * f[:, 1, None] - ay * f[:, 0, None]
    if pri_cols.size:
        W[:, pri_cols] = f @ pri_axes
    return W.reshape(m, s, -1)


def loop_constraints(obj: KinematicObject, basis=DEFAULT_BASIS) -> np.ndarray:
    """Velocity constraints ``A`` (2 · loops, n + 2) of the loop joints, in ``basis``'s coordinates.

    Loop ``(a, b, c)`` gives the rows ``J_a(c) - J_b(c)``: the two links'
    points at ``c`` move alike (``A q̇ = 0``).  ``J`` is the transpose of the
    wrench map, so in a scaled basis the constraint is in scaled coordinates.
    """
    basis = resolve_basis(obj, basis)
    B = basis_matrix(obj, basis)
    rows = []
    unit = np.eye(2)[None]  # forces e_x, e_y: (1, 2, 2)
    for lp in obj.loops:
        c = np.asarray(lp.at, dtype=float)[None]
        Ja = _jacobian_wrenches(obj, lp.a, c, unit)[0]  # (2, n+2) = J_a(c)
        Jb = _jacobian_wrenches(obj, lp.b, c, unit)[0]
        rows.append((Ja - Jb) @ B.T)
    return np.concatenate(rows, axis=0) if rows else np.zeros((0, obj.n_links + 2))


def _unit_classes(obj: KinematicObject) -> np.ndarray:
    """Int (n + 2,): the unit of each coordinate: 0 the translations ``x, y``, 1 rotations (θ, revolute), 2 prismatic.

    The wrench coordinates of one class share a unit (forces; moments divided
    by ``torque_length``, which scale with the object's size; forces), and so
    do the columns of :func:`loop_constraints` (none; lengths / ``torque_length``;
    pure numbers).
    """
    units = np.full(obj.n_links + 2, 2)
    units[:2] = 0
    units[_rotational(obj)] = 1
    return units


def _null_space_by_units(A: np.ndarray, units: np.ndarray, rtol: float) -> np.ndarray:
    """Orthonormal ``N`` (c, d) of the null space of ``A`` (r, c), built so that it does not mix units.

    An SVD of ``A`` gives some orthonormal basis of the null space, one that
    mixes coordinates of every unit (a reduced coordinate ``x + 0.3 φ_1 - …``)
    so that each reduced wrench coordinate is a sum of a force and of moments
    (``∝`` the object's size ``s``): at ``s = 1e9`` the force part is 1e-9 of
    the coordinate, and no later column scaling can bring it back (the rank
    drops).  ``Q`` is the same for every orthonormal basis, so this one is
    chosen instead:

    * the coordinates whose column of ``A`` is zero (the rigid motions ``x, y,
      θ``, joints on no loop) are free: unit vectors, exactly;
    * the other columns are divided by the largest column norm of their unit
      class, which makes the matrix, its rank (``rtol`` relative to the
      largest singular value) and its null space independent of the object's
      size and of ``torque_length``;
    * motions of one unit class only (the whole null space for revolute
      loops) are the null space of that class's columns;
    * the rest, motions that need joints of both classes (a slider-crank's),
      is orthogonal to those; it is orthonormalized in the unscaled
      coordinates by its singular values and right singular vectors
      (``K V / σ``), a product that keeps each coordinate's relative
      accuracy (at large sizes its rotational entries are about ``1/s`` of its
      prismatic ones; its reduced wrench coordinates weigh both alike).
    """
    c = A.shape[1]
    norms = np.sqrt(np.einsum("ij,ij->j", A, A))
    live = norms > 0
    free = np.eye(c)[:, ~live]
    if not live.any():
        return free
    cols = np.flatnonzero(live)
    u = units[cols]
    classes = np.unique(u).tolist()
    scale = np.empty(cols.size)
    for k in classes:
        scale[u == k] = norms[cols[u == k]].max()
    Az = A[:, cols] / scale
    pure, ranges, parts = [], [], []
    for k in classes:
        on = np.flatnonzero(u == k)
        rank, V = numerical_span(Az[:, on], rtol)
        P = np.zeros((cols.size, on.size - rank))
        P[on] = V[:, rank:]
        pure.append(P)
        R = np.zeros((cols.size, rank))  # the class's motions that move the loop joints
        R[on] = V[:, :rank]
        ranges.append(R)
        parts.append(Az[:, on] @ V[:, :rank])
    blocks = [free] + [_embed(P, cols, c) for P in pure]
    if len(classes) > 1:  # motions through both classes: x = R y with Az R y = 0
        rank, V = numerical_span(np.concatenate(parts, axis=1), rtol)
        K = np.concatenate(ranges, axis=1) @ V[:, rank:]
        if K.shape[1]:
            # back to the basis' coordinates, then orthonormal there: K V / σ is a product, which keeps each
            # row's relative accuracy (an explicit QR factor would not, in rows 1/s of the others)
            K = K / scale[:, None]
            _, sv, vt = np.linalg.svd(K, full_matrices=False)
            K = K @ (vt.T / sv)
            blocks.append(_embed(K, cols, c))
    return np.concatenate(blocks, axis=1)


def _embed(M: np.ndarray, rows: np.ndarray, c: int) -> np.ndarray:
    """``M`` (len(rows), k) as the rows ``rows`` of a (c, k) array of zeros."""
    out = np.zeros((c, M.shape[1]))
    out[rows] = M
    return out


def loop_null_space(obj: KinematicObject, basis=DEFAULT_BASIS) -> np.ndarray:
    """Orthonormal basis ``N`` (n + 2, d) of the null space of :func:`loop_constraints`.

    The identity when the object has no loops.  Computed once per object
    and ``torque_length`` (cached on the object).  Its columns do not mix
    coordinates of different units (:func:`_null_space_by_units`): the rank
    (``DEFAULT.rank_rtol`` relative to the largest singular value of the
    constraints, each unit class of columns scaled to unit largest norm) and
    the force-closure verdicts on it are the same at every size of the object
    and every ``torque_length``.
    """
    basis = resolve_basis(obj, basis)
    key = ("null_space", basis.kind, basis.torque_length)
    N = obj._cache.get(key)
    if N is None:
        A = loop_constraints(obj, basis)
        if A.shape[0] == 0:
            N = np.eye(obj.n_links + 2)
        else:
            N = _null_space_by_units(A, _unit_classes(obj), DEFAULT.rank_rtol)
        N.setflags(write=False)
        obj._cache[key] = N
    return N


def as_basis(basis, obj: KinematicObject | None = None) -> WrenchBasis:
    """Accept a :class:`WrenchBasis` or its kind as a string; with ``obj``, :func:`resolve_basis` it."""
    if isinstance(basis, str):
        basis = WrenchBasis(basis)
    if not isinstance(basis, WrenchBasis):
        raise InputError(f"basis must be a WrenchBasis or one of {', '.join(BASIS_KINDS)}, got {basis!r}", field="basis")
    return basis if obj is None else resolve_basis(obj, basis)


def with_torque_length(basis, torque_length: float | None = None) -> WrenchBasis:
    """:func:`as_basis` of ``basis``, its ``torque_length`` replaced by ``torque_length`` when that is given."""
    basis = as_basis(basis)
    return basis if torque_length is None else WrenchBasis(basis.kind, torque_length)
