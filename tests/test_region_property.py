"""Every region of every backend × rule keeps the guarantee, at every scale, or is refused clearly.

Random serial objects (1–3 links of random shapes) are scaled by 1e-9 … 1e3;
on each, an FC grasp from the search gets regions for every rule and
backend.  Each answer is either

* regions that pass an independent brute-force check: every region holds
  its contact (rules ``primitive`` and ``cone``), and every grasp drawn from
  the regions (all end-point combinations, plus random draws) has a quality,
  computed here without Qhull or the library's wrench code, of at least
  ``q`` up to the verify allowance (``2 · zone_rtol · q``); ``Q0`` and ``q``
  are recomputed the same way; or
* an :class:`~icr_opt.errors.IcrError` that says why (never another exception).

``verify`` on the same result agrees with the brute force.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from conftest import reference_primitives
from hypothesis import given, reject
from hypothesis import strategies as st
from strategies import brute_force_quality, default_counts, fixed, objects

from icr_opt.errors import IcrError
from icr_opt.icr import RULES, compute_icrs, verify_icrs
from icr_opt.search import find_fc_grasp
from icr_opt.tolerance import DEFAULT

SCALES = (1e-9, 1e-6, 1e-3, 1.0, 1e3)
BACKENDS = ("hull", "conic")
#: the phrases of the clear refusals compute_icrs may give
REFUSALS = ("not small against the quality threshold", "not force closure")


def scaled_brute_force_quality(points: np.ndarray) -> float:
    """:func:`brute_force_quality` made in coordinates divided by each column's largest value.

    The diagonal map keeps which hyperplanes support the hull; offsets are
    mapped back (``h = h' / ‖a' / D‖``).  Without it the brute force's own
    tolerance (relative to the largest wrench) is as large as Q on tiny
    objects, whose torques are far below their forces.
    """
    D = np.max(np.abs(points), axis=0)
    D[D == 0] = 1.0
    X = points / D
    N, d = X.shape
    scale = float(np.max(np.linalg.norm(X, axis=1)))
    if brute_force_quality(X) == 0.0:  # FC is invariant under the map
        return 0.0
    subsets = np.array(list(itertools.combinations(range(N), d)))
    P = X[subsets]  # (S, d, d)
    _, s, vt = np.linalg.svd(P[:, 1:, :] - P[:, :1, :], full_matrices=True)
    keep = s[:, -1] > 1e-9 * scale if d > 1 else np.ones(len(subsets), dtype=bool)
    a = vt[keep, -1, :]  # (S', d) unit normals through d points
    h = np.einsum("sd,sd->s", a, P[keep, 0, :])
    side = X @ a.T - h  # (N, S')
    back = np.linalg.norm(a / D, axis=1)
    best = np.inf
    for sign in (1.0, -1.0):
        supporting = np.all(sign * side <= 1e-12 * scale, axis=0)
        if supporting.any():
            best = min(best, float(np.min(sign * h[supporting] / back[supporting])))
    return best if np.isfinite(best) and best > 0 else 0.0


def reference_quality(obj, pairs, mu: float) -> float:
    contacts = [(l, obj.links[l].points[j], obj.links[l].normals[j]) for l, j in pairs]
    return scaled_brute_force_quality(reference_primitives(obj.joints, contacts, mu))


def region_grasps(regions, rng, n_random: int = 12, cap: int = 64) -> list:
    ends = [r.ends for r in regions]
    combos = list(itertools.product(*ends))
    if len(combos) > cap:
        combos = [combos[i] for i in rng.choice(len(combos), cap, replace=False)]
    combos += [tuple(int(r.indices[rng.integers(r.size)]) for r in regions) for _ in range(n_random)]
    return combos


def check_result(obj, grasp, res, rule: str) -> int:
    """The brute-force check of one result; returns the number of grasps tested."""
    pairs = grasp
    q0 = reference_quality(obj, pairs, res.mu)
    assert q0 > 0 and res.quality == pytest.approx(q0, rel=1e-6)
    assert res.quality_threshold == pytest.approx(res.fraction * q0, rel=1e-6)
    for r, (link, index) in zip(res.regions, pairs):
        assert r.link == link
        if rule != "paper":
            assert r.contains(index), f"rule {rule}: the contact itself is not in its region"
    if any(r.size == 0 for r in res.regions):
        return 0
    q = res.quality_threshold
    floor = q * (1 - 2 * DEFAULT.zone_rtol)
    rng = np.random.default_rng(0)
    links = [l for l, _ in pairs]
    tested = region_grasps(res.regions, rng)
    for idx in tested:
        Q = reference_quality(obj, list(zip(links, idx)), res.mu)
        assert Q >= floor, f"rule {rule}, backend {res.backend}: grasp {list(zip(links, idx))} has Q = {Q:.6g} < q = {q:.6g}"
    v = verify_icrs(obj, res, samples=10)
    assert v.ok and v.worst_quality >= q - v.allowance
    return len(tested)


CASE = {"drawn": objects(min_links=1, max_links=3, max_samples=40), "scale": st.sampled_from(SCALES),
        "search_seed": st.integers(0, 50), "fraction": st.sampled_from([0.5, 0.8, 1.0])}


@fixed(30)
@given(**CASE)
def test_every_region_passes_brute_force_or_is_refused(drawn, scale, search_seed, fraction):
    regions_or_refusal(drawn, scale, search_seed, fraction)


@pytest.mark.slow
@fixed(300)
@given(**CASE)
def test_every_region_passes_brute_force_or_is_refused_sweep(drawn, scale, search_seed, fraction):
    regions_or_refusal(drawn, scale, search_seed, fraction)


def regions_or_refusal(drawn, scale, search_seed, fraction):
    _, _, obj = drawn
    obj = obj.transformed(0.3, (scale, -2 * scale), scale)
    try:
        grasp = find_fc_grasp(obj, default_counts(obj.n_links), seed=search_seed, max_iter=300).grasp.pairs()
    except IcrError:
        reject()
    for backend in BACKENDS:
        for rule in RULES:
            try:
                res = compute_icrs(obj, grasp, fraction=fraction, rule=rule, backend=backend)
            except IcrError as exc:
                assert any(p in str(exc) for p in REFUSALS), str(exc)
                continue
            check_result(obj, grasp, res, rule)


@pytest.mark.parametrize("scale", SCALES)
def test_paper_example_regions_at_every_scale(examples, scale):
    """A fixed case per scale (paper_ex2, torque_length = scale so that q stays resolvable)."""
    from icr_opt.wrench import WrenchBasis

    obj = examples["paper_ex2"].transformed(0.0, (0.0, 0.0), scale)
    grasp = find_fc_grasp(obj, seed=1).grasp.pairs()
    for rule in RULES:
        try:
            res = compute_icrs(obj, grasp, fraction=0.5, rule=rule, basis=WrenchBasis("absolute", scale))
        except IcrError as exc:
            assert any(p in str(exc) for p in REFUSALS), str(exc)
            continue
        assert all(r.size for r in res.regions) or rule == "paper"
        rng = np.random.default_rng(1)
        links = [l for l, _ in grasp]
        for idx in region_grasps(res.regions, rng, n_random=6, cap=16) if all(r.size for r in res.regions) else []:
            Q = analyze_quality_torque_scaled(obj, list(zip(links, idx)), res.mu, scale)
            assert Q >= res.quality_threshold * (1 - 2 * DEFAULT.zone_rtol)


def analyze_quality_torque_scaled(obj, pairs, mu, L):
    contacts = [(l, obj.links[l].points[j], obj.links[l].normals[j]) for l, j in pairs]
    P = reference_primitives(obj.joints, contacts, mu)
    P[:, 2:] /= L
    return scaled_brute_force_quality(P)
