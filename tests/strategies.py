"""Shared generators for the hardening tests: random articulated objects and grasps.

Hypothesis draws the structure (number of links, shape of each link, friction,
sample count, seeds); the geometry itself comes from a NumPy generator seeded
by a drawn integer.  Shrinking therefore works on the structure, and every
example is reproducible from its printed parameters.

All settings are derandomized and use no example database, so a run tests the
same examples every time (``fixed(n)``).
"""

from __future__ import annotations

import functools
import itertools
from fractions import Fraction

import numpy as np
from hypothesis import HealthCheck, reject, settings
from hypothesis import strategies as st

from icr_opt import IcrError, analyze_grasp, link_from_ellipse, link_from_polygon, serial_object
from icr_opt.search import find_fc_grasp

SHAPES = ("convex", "star", "ellipse")

_PROFILE = dict(
    derandomize=True,
    deadline=None,
    database=None,
    print_blob=False,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large],
)


def fixed(max_examples: int) -> settings:
    """Reproducible hypothesis settings with ``max_examples`` examples."""
    return settings(max_examples=max_examples, **_PROFILE)


# --------------------------------------------------------------------------- geometry


def _frame(direction: float) -> np.ndarray:
    c, s = np.cos(direction), np.sin(direction)
    return np.array([[c, -s], [s, c]])


def make_link(kind: str, rng: np.random.Generator, center, direction: float, half_length: float,
              half_width: float, samples: int):
    """One link of shape ``kind`` roughly covering a segment of half length ``half_length``.

    * ``ellipse``: the ellipse with those semi-axes;
    * ``convex``: a polygon with 3–8 vertices on that ellipse (convex);
    * ``star``: a star-shaped polygon with 5–10 vertices at random radii
      (usually not convex).
    """
    center = np.asarray(center, dtype=float)
    a, b = float(half_length), float(half_width)
    if kind == "ellipse":
        return link_from_ellipse(center, (a, b), direction, samples)
    if kind == "convex":
        k = int(rng.integers(3, 9))
        # Angles with a minimum gap so that no two vertices nearly coincide.
        gaps = rng.uniform(0.5, 1.5, size=k)
        theta = np.cumsum(gaps) / gaps.sum() * 2 * np.pi + rng.uniform(0, 2 * np.pi)
        radius = np.ones(k)
    elif kind == "star":
        k = int(rng.integers(5, 11))
        theta = (np.arange(k) + rng.uniform(-0.3, 0.3, size=k)) / k * 2 * np.pi
        radius = rng.uniform(0.45, 1.0, size=k)
    else:  # pragma: no cover - programming error in a test
        raise ValueError(kind)
    local = np.stack([a * radius * np.cos(theta), b * radius * np.sin(theta)], axis=1)
    verts = local @ _frame(direction).T + center
    edges = np.roll(verts, -1, axis=0) - verts
    perimeter = float(np.linalg.norm(edges, axis=1).sum())
    return link_from_polygon(verts, perimeter / samples)


def build_object(kinds, mu: float, seed: int, samples: int, name: str = "random"):
    """A serial chain with one link per entry of ``kinds`` (geometry from ``seed``)."""
    rng = np.random.default_rng(seed)
    n = len(kinds)
    joints = [np.array([rng.uniform(-1, 1), rng.uniform(-1, 1)])]
    heading = rng.uniform(0, 2 * np.pi)
    for _ in range(n):
        heading += rng.uniform(-1.2, 1.2)
        step = rng.uniform(1.0, 2.0)
        joints.append(joints[-1] + step * np.array([np.cos(heading), np.sin(heading)]))
    joints = np.array(joints)
    links = []
    for i, kind in enumerate(kinds):
        seg = joints[i + 1] - joints[i]
        length = float(np.linalg.norm(seg))
        direction = float(np.arctan2(seg[1], seg[0]))
        links.append(make_link(kind, rng, 0.5 * (joints[i] + joints[i + 1]), direction,
                               0.5 * length + rng.uniform(0.15, 0.4), rng.uniform(0.3, 0.7), samples))
    return serial_object(links, joints, mu, name)


def default_counts(n_links: int) -> tuple:
    """Contacts per link used by the tests: 3 for one link, else 2, 1, …, 1, 2."""
    return (3,) if n_links == 1 else tuple([2] + [1] * (n_links - 2) + [2])


# --------------------------------------------------------------------------- strategies


class Case:
    """A random object with a grasp on it (a plain class so that failures print short)."""

    __slots__ = ("obj", "grasp", "kinds", "seed")

    def __init__(self, obj, grasp, kinds, seed):
        self.obj, self.grasp, self.kinds, self.seed = obj, list(grasp), tuple(kinds), seed

    def __repr__(self) -> str:  # short, so that falsifying examples stay readable
        return f"Case(kinds={self.kinds}, mu={self.obj.friction:.3g}, seed={self.seed}, grasp={self.grasp})"


@st.composite
def objects(draw, min_links: int = 1, max_links: int = 4, mu=None, min_samples: int = 20, max_samples: int = 56):
    """(kinds, object): a random serial chain of 1–4 links of random shapes."""
    n = draw(st.sampled_from(range(min_links, max_links + 1)))
    kinds = tuple(draw(st.lists(st.sampled_from(SHAPES), min_size=n, max_size=n)))
    friction = draw(st.floats(0.2, 1.0)) if mu is None else mu
    seed = draw(st.integers(0, 2**31 - 1))
    samples = draw(st.integers(min_samples, max_samples))
    return kinds, seed, build_object(kinds, friction, seed, samples)


@st.composite
def fc_cases(draw, min_links: int = 1, max_links: int = 4, extra_contacts: int = 0, max_iter: int = 400):
    """A random object and a force-closure grasp found on it by the grasp search.

    Examples whose search fails are rejected (rare; they are not what is tested).
    """
    kinds, seed, obj = draw(objects(min_links, max_links))
    counts = list(default_counts(obj.n_links))
    for _ in range(extra_contacts):
        counts[draw(st.integers(0, obj.n_links - 1))] += 1
    search_seed = draw(st.integers(0, 1000))
    try:
        res = find_fc_grasp(obj, counts, seed=search_seed, max_iter=max_iter)
    except IcrError:
        reject()
    return Case(obj, res.grasp.pairs(), kinds, seed)


@st.composite
def random_cases(draw, min_links: int = 1, max_links: int = 4):
    """A random object and a random grasp on it (force closure or not)."""
    kinds, seed, obj = draw(objects(min_links, max_links))
    grasp = []
    for i in range(obj.n_links):
        for _ in range(draw(st.integers(1 if i == obj.n_links - 1 else 0, 3))):
            grasp.append((i, draw(st.integers(0, obj.links[i].size - 1))))
    return Case(obj, grasp, kinds, seed)


# --------------------------------------------------------------------------- an independent reference


def brute_force_quality(points: np.ndarray, rtol: float = 1e-9) -> float:
    """Q by enumerating every hyperplane through ``d`` of the points (no Qhull).

    Returns the smallest offset over the supporting hyperplanes when the
    origin is strictly inside the hull (full-dimensional), else 0.  Only for
    small inputs: the cost is ``C(N, d)``.
    """
    points = np.asarray(points, dtype=float)
    N, d = points.shape
    scale = float(np.max(np.linalg.norm(points, axis=1)))
    if N < d + 1 or np.linalg.matrix_rank(points - points.mean(axis=0), tol=rtol * scale) < d:
        return 0.0
    subsets = np.array(list(itertools.combinations(range(N), d)))
    P = points[subsets]  # (S, d, d)
    # Normal of the hyperplane through the d points: null vector of the differences.
    D = P[:, 1:, :] - P[:, :1, :]  # (S, d-1, d)
    _, s, vt = np.linalg.svd(D, full_matrices=True)
    normals = vt[:, -1, :]  # (S, d)
    # Keep only subsets that really span a hyperplane.
    spans = s[:, -1] > rtol * scale if d > 1 else np.ones(len(subsets), dtype=bool)
    normals, P = normals[spans], P[spans]
    offsets = np.einsum("sd,sd->s", normals, P[:, 0, :])
    side = points @ normals.T - offsets  # (N, S)
    tol = 1e-9 * scale
    best = np.inf
    for sign in (1.0, -1.0):
        supporting = np.all(sign * side <= tol, axis=0)
        if np.any(supporting):
            best = min(best, float(np.min(sign * offsets[supporting])))
    return best if np.isfinite(best) and best > 0 else 0.0


# --------------------------------------------------------------------------- is the conic backend usable?


@functools.lru_cache(maxsize=None)
def conic_problem(rule: str | None = None) -> str | None:
    """None when ``backend="conic"`` answers a simple FC question (and, with ``rule``, computes ICRs).

    Otherwise a short reason, used to skip the conic tests while that backend
    is missing or not yet wired into :func:`analyze_grasp` / :func:`compute_icrs`.
    """
    from icr_opt.icr import compute_icrs

    L = link_from_polygon([[-1, -0.5], [1, -0.5], [1, 0.5], [-1, 0.5]], 0.1)
    obj = serial_object([L], [[0.0, 0.0], [1.0, 0.0]], 0.5)
    grasp = [(0, L.nearest_index(p)[0]) for p in ((-1.0, 0.0), (1.0, 0.0), (0.0, 0.5))]
    try:
        res = analyze_grasp(obj, grasp, backend="conic")
        if not res.force_closure:
            return "conic backend says a plain FC grasp is not FC"
        if rule is not None:
            for backend in ("hull", "conic"):
                compute_icrs(obj, grasp, rule=rule, backend=backend)
    except Exception as exc:  # noqa: BLE001 - any failure means: not usable yet
        return f"{type(exc).__name__}: {exc}"
    return None


def chain12():
    """A serial chain of 12 ellipses (d = 14) and an FC grasp on it (found by ``find_fc_grasp(obj, seed=0)``).

    Its search zones have ~10^4 facet rows each: the case where the cone rule must stay linear in the rows.
    """
    n = 12
    links = [link_from_ellipse([1.0 + 2 * i, 0.0], [1.2, 0.5], 0.0, 120) for i in range(n)]
    obj = serial_object(links, [[2.0 * i, 0.0] for i in range(n + 1)], 1.0, "chain12")
    grasp = [(0, 23), (0, 62), (1, 81), (2, 23), (3, 73), (4, 104), (5, 48), (6, 12), (7, 84), (8, 12), (9, 12),
             (10, 73), (11, 76), (11, 4)]
    return obj, grasp


def serial_chain(n: int, samples: int = 60, mu: float = 0.5):
    """A serial chain of ``n`` ellipses (wrench dimension ``n + 2``) whose joints zig-zag (no three in a line).

    Link ``i`` is the ellipse around the segment from joint ``i`` to joint
    ``i + 1`` (half-axes: half the segment plus 0.3, and 0.45), ``samples``
    boundary samples each; the many-link searches' test object (10 to 16 links).
    """
    joints = np.array([[1.6 * i, 0.35 * (i % 2)] for i in range(n + 1)])
    links = []
    for i in range(n):
        seg = joints[i + 1] - joints[i]
        angle = float(np.arctan2(seg[1], seg[0]))
        links.append(link_from_ellipse(0.5 * (joints[i] + joints[i + 1]), [0.5 * float(np.hypot(*seg)) + 0.3, 0.45],
                                       angle, samples))
    return serial_object(links, joints, mu, f"chain{n}")


def exact_cone_hit(b, c) -> bool:
    """Some λ in [0, 1] with b_k + λ (c_k − b_k) ≥ 0 for every k, decided in rationals (b: at w_r, c: at w_l)."""
    lo, hi = Fraction(0), Fraction(1)
    for bk, ck in zip(map(Fraction, b), map(Fraction, c)):
        if bk < 0 and ck < 0:
            return False
        if bk < 0:
            lo = max(lo, bk / (bk - ck))
        elif ck < 0:
            hi = min(hi, bk / (bk - ck))
    return lo <= hi


def integer_link(rng, d: int, m: int):
    """Primitives ``(d, 2m)`` and zone sets of small integers: exact products, rows exactly 0 at an end, b == c."""
    flat_t = rng.integers(-2, 3, size=(d, 2 * m)).astype(float)
    same = rng.integers(0, m, size=m // 2 + 1)
    flat_t[:, 2 * same] = flat_t[:, 2 * same + 1]                # w_l == w_r (μ = 0, or a degenerate cone)
    sets = []
    for _ in range(int(rng.integers(0, 5))):                      # contacts (maybe none), zones (maybe none, or empty)
        zones = []
        for _ in range(int(rng.integers(0, 4))):
            A = rng.integers(-2, 3, size=(int(rng.integers(0, 5)), d)).astype(float)
            if A.shape[0] > 1:
                A[-1] = A[0]                                      # a duplicate row
            zones.append(A)
        sets.append(zones)
    return flat_t, sets


def random_grasps(obj, n: int, seed: int) -> list:
    """``n`` random grasps of 2–7 contacts on ``obj`` (any link, any sample; repeats allowed), seeded."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        g = []
        for _ in range(int(rng.integers(2, 8))):
            link = int(rng.integers(obj.n_links))
            g.append((link, int(rng.integers(obj.links[link].size))))
        out.append(g)
    return out
