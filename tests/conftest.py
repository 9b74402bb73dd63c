"""Shared fixtures: built-in objects and an independent wrench / quality reference.

The reference functions below re-derive everything from docs/concepts.md §2–5 with
plain loops and ``scipy.spatial.ConvexHull``; they do not import the
library's wrench or backend code, so tests can compare against them.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull, QhullError

import icr_opt


def _cross(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def reference_wrench(joints, link: int, point, force) -> np.ndarray:
    """Paper-basis wrench of ``force`` at ``point`` on ``link`` of a serial chain (docs/concepts.md §2)."""
    joints = np.asarray(joints, dtype=float)
    n = joints.shape[0] - 1
    f = np.asarray(force, dtype=float)
    tau = np.zeros(n)
    for k in range(n):
        if k < link:
            tau[k] = _cross(joints[k + 1] - joints[k], f)
        elif k == link:
            tau[k] = _cross(np.asarray(point, dtype=float) - joints[k], f)
    return np.concatenate([f, tau])


def _reference_jacobian_wrench(obj, link: int, point, force) -> np.ndarray:
    """Relative-basis wrench ``J_link(point)ᵀ force`` before loop reduction (docs/kinematics.md), plain loops."""
    f = np.asarray(force, dtype=float)
    p = np.asarray(point, dtype=float)
    path = set()
    k = link
    while k >= 0:
        path.add(k)
        k = int(obj.parents[k])
    w = [f[0], f[1], _cross(p - obj.origin, f)]
    for j in range(1, obj.n_links):
        if j not in path:
            w.append(0.0)
        elif obj.joint_types[j] == "prismatic":
            w.append(float(np.dot(obj.axes[j], f)))
        else:
            w.append(_cross(p - obj.anchors[j], f))
    return np.array(w)


def reference_object_wrench(obj, link: int, point, force) -> np.ndarray:
    """Default-basis wrench on any object: the paper's formula for chains given by ``joints``, else the
    Jacobian; absolute link angles for revolute trees, relative otherwise; loops reduced by
    ``scipy.linalg.null_space`` (an orthonormal basis computed independently of the library)."""
    from scipy.linalg import null_space

    if obj.joints is not None:
        return reference_wrench(obj.joints, link, point, force)
    w = _reference_jacobian_wrench(obj, link, point, force)
    if obj.loops:
        rows = []
        for lp in obj.loops:
            for e in np.eye(2):
                rows.append(_reference_jacobian_wrench(obj, lp.a, lp.at, e) - _reference_jacobian_wrench(obj, lp.b, lp.at, e))
        return null_space(np.array(rows)).T @ w
    if "prismatic" in obj.joint_types:
        return w
    tau = w[2:].copy()
    for c in range(1, obj.n_links):  # absolute angles: subtract each child's relative torque from its parent's
        tau[obj.parents[c]] -= w[2 + c]
    return np.concatenate([w[:2], tau])


def reference_object_primitives(obj, contacts, mu: float) -> np.ndarray:
    """Primitive wrenches ``(2k, d)`` of ``contacts`` = [(link, point, inward normal), ...] on ``obj``."""
    return _primitives(lambda link, p, f: reference_object_wrench(obj, link, p, f), contacts, mu)


def _primitives(wrench, contacts, mu: float) -> np.ndarray:
    rows = []
    for link, p, nrm in contacts:
        nrm = np.asarray(nrm, dtype=float)
        t = np.array([-nrm[1], nrm[0]])
        rows.append(wrench(link, p, nrm + mu * t))
        rows.append(wrench(link, p, nrm - mu * t))
    return np.array(rows)


def reference_primitives(joints, contacts, mu: float) -> np.ndarray:
    """Primitive wrenches ``(2k, d)`` of ``contacts`` = [(link, point, inward normal), ...]."""
    return _primitives(lambda link, p, f: reference_wrench(joints, link, p, f), contacts, mu)


def reference_quality(points) -> float:
    """Distance from the origin to the nearest facet hyperplane, 0 if the origin is not strictly inside."""
    points = np.asarray(points, dtype=float)
    n, d = points.shape
    if n < d + 1 or np.linalg.matrix_rank(points - points.mean(axis=0), tol=1e-9) < d:
        return 0.0
    try:
        hull = ConvexHull(points)
    except QhullError:
        return 0.0
    dist = -hull.equations[:, -1]  # equations: a·x + b ≤ 0 inside, |a| = 1
    q = float(dist.min())
    return q if q > 1e-12 else 0.0


@pytest.fixture(scope="session")
def ref():
    """The independent reference functions, as a namespace."""

    class Ref:
        wrench = staticmethod(reference_wrench)
        primitives = staticmethod(reference_primitives)
        object_wrench = staticmethod(reference_object_wrench)
        object_primitives = staticmethod(reference_object_primitives)
        quality = staticmethod(reference_quality)

    return Ref


@pytest.fixture(scope="session")
def examples():
    """Every built-in example object, by name."""
    return {name: icr_opt.load_object(name) for name in icr_opt.builtin_examples()}


def reference_buried(obj, link: int, rtol: float = 1e-6) -> np.ndarray:
    """Samples of ``link`` inside another link's contour and farther than ``rtol · diagonal`` from it.

    Independent of the library's shapely code: matplotlib's point-in-polygon
    test and a plain point-to-segment distance.
    """
    from matplotlib.path import Path

    allpts = np.concatenate([L.points for L in obj.links])
    tol = rtol * float(np.linalg.norm(allpts.max(axis=0) - allpts.min(axis=0)))
    P = obj.links[link].points
    out = np.zeros(P.shape[0], dtype=bool)
    for j, other in enumerate(obj.links):
        if j == link:
            continue
        inside = Path(other.points).contains_points(P)
        a, b = other.points, np.roll(other.points, -1, axis=0)
        ab = b - a
        t = np.clip(np.einsum("pmk,mk->pm", P[:, None, :] - a[None], ab) / np.einsum("mk,mk->m", ab, ab), 0, 1)
        dist = np.linalg.norm(P[:, None, :] - (a[None] + t[..., None] * ab[None]), axis=2).min(axis=1)
        out |= inside & (dist > tol)
    return out
