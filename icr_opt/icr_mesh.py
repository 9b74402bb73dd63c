"""Independent contact regions on mesh surfaces (see ``docs/three_d.md``).

From an FC grasp with pyramid quality ``Q_0`` (``cone_edges`` edges, the
``hull`` backend's) and threshold ``q = fraction · Q_0``:

* every pyramid edge wrench ``v`` that is a hull vertex gets the zone
  ``S_v = {w : a_k · w ≥ q for every facet k incident to v}`` (the zones come
  from Qhull for both backends);
* a vertex of the contact's link qualifies under the rule:

  - ``primitive``: each zone holds one of the vertex's ``m`` pyramid edges;
  - ``cone``: each zone holds some force of the vertex's **exact** circular
    cone — in the tangent plane a disc against a polygon: ``τ`` with
    ``‖τ‖ ≤ 1`` and ``c_r + g_r · τ ≥ 0`` for the zone's rows
    (``c_r = a_r · G n − q``, ``g_r = μ (a_r · G t₁, a_r · G t₂)``); decided in
    closed form (``hull``: the polygon's point nearest the centre, among the
    centre, the feet on its edge lines and its corners) or by batched SOCPs
    (``conic``: its ``cone_zone_hits``, :func:`icr_opt.backends.conic.circular.cone_zone_margins`);
  - ``paper``: one pyramid edge lies in every zone of the contact;

* the region of a contact is the connected set of qualifying, reachable
  vertices containing the contact on the mesh-edge graph (grown breadth
  first, each ring tested in one vectorized batch).

The computation is the contour's (:func:`icr_opt.icr_zones.grow_regions`);
this module gives it the mesh's parts (:data:`MESH_PARTS`: the vertex tests
and the 3D result) and the cone rule's closed form.

Guarantee: any grasp with one vertex from each region is FC with quality
≥ q — on the pyramid for rules ``primitive`` and ``paper``, on the exact
cones for rule ``cone`` (the exact cone contains the pyramid, so the exact Q
is ≥ q for every rule).  :func:`icr_opt.icr.verify_icrs` re-tests it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InputError
from .icr_results import IcrResult
from .icr_zones import SurfaceParts, grow_regions
from .object3d import Object3D
from .tolerance import DEFAULT, DISC_ROUNDING, TINY, Tolerances, zone_slack
from .wrench3d import (
    DEFAULT_CONE_EDGES,
    lazy_force_maps,
    lazy_pyramids,
    link_pyramids,
    pyramid_primitives,
)

__all__ = [
    "IcrResult3D",
    "MESH_PARTS",
    "compute_icrs_3d",
    "disc_hits_polygon",
    "disc_hits_polygon_lazy",
]


@dataclass(frozen=True, eq=False)
class IcrResult3D(IcrResult):
    """:class:`~icr_opt.icr.IcrResult` on a 3D object; regions hold mesh vertex indices (``start = stop = -1``)."""

    cone_edges: int = DEFAULT_CONE_EDGES

    def to_dict(self, obj=None) -> dict:
        """JSON as in 2D, plus ``space_dim``, ``cone_edges`` and, with ``obj``, each region's surface ``area``."""
        out = super().to_dict(obj)
        out["space_dim"] = 3
        out["cone_edges"] = int(self.cone_edges)
        if obj is not None:
            for rd, a in zip(out["regions"], self.areas(obj)):
                rd["area"] = a
        return out

    def areas(self, obj) -> list:
        """Surface area of each region (its vertices' shares, :attr:`MeshLink.vertex_areas`), in grasp order."""
        return [float(obj.links[r.link].vertex_areas[r.indices].sum()) for r in self.regions]

    def csv_rows(self, obj) -> list:
        """One row per region vertex: ``(contact, link, index, x, y, z, nx, ny, nz)``, regions in grasp order."""
        rows = []
        for c, r in enumerate(self.regions):
            L = obj.links[r.link]
            for j in r.indices.tolist():
                rows.append((c, r.link, j, *L.vertices[j].tolist(), *L.normals[j].tolist()))
        return rows


def disc_hits_polygon(c: np.ndarray, g: np.ndarray, slack: float = 0.0, chunk: int = 4_000_000,
                      witness: bool = False):
    """Does the unit disc meet the polygon ``{τ : c_r + g_r · τ ≥ −slack ∀r}``? (exact, vectorized).

    Parameters
    ----------
    c : ndarray, shape (P, R)
    g : ndarray, shape (P, R, 2)
        Rows padded with ``c = +inf`` (or any always-true line) are ignored.
    chunk : int
        Bound on the ``(p, R, R)`` work arrays' entries (points are processed
        in chunks of at most ``chunk / R²``).

    witness : bool
        Also return, for each point, the polygon's point nearest the centre
        when it lies in the disc (``(P, 2)``; zeros where there is no hit).

    Returns
    -------
    ndarray of bool, shape (P,)
        (and the witnesses, with ``witness``)

    Method: the polygon meets the disc iff it contains the centre or one of
    its edges comes within distance 1 of the centre (its point nearest the
    centre is then on its boundary).  For each line ``r`` the part of it
    inside the polygon is an interval ``[lo, hi]`` of ``s`` in ``τ = foot_r +
    s · dir_r`` (``foot_r`` the line's point nearest the centre): one 1-D
    intersection over the other lines; its point nearest the centre is at
    ``s* = clip(0, lo, hi)``, at distance ``sqrt(‖foot_r‖² + s*²)``.  So
    ``O(R²)`` per point (the corner enumeration it replaces was ``O(R³)``).
    """
    c = np.asarray(c, dtype=float)
    g = np.asarray(g, dtype=float)
    P, R = c.shape
    if R == 0:
        return np.ones(P, dtype=bool)
    cs = c + slack
    fin = np.isfinite(cs)
    eps = DISC_ROUNDING * max(1.0, float(np.max(np.abs(cs[fin]), initial=1.0)))
    out = np.all(cs >= -eps, axis=1)                                    # the centre is in the polygon
    where = np.zeros((P, 2))
    rows = np.flatnonzero(~out)
    step = max(1, int(chunk) // (R * R))
    for s0 in range(0, rows.size, step):
        rr = rows[s0:s0 + step]
        C, Gm = cs[rr], g[rr]                                          # (p, R), (p, R, 2)
        gn2 = np.einsum("prj,prj->pr", Gm, Gm)
        live = np.isfinite(C) & (gn2 > 0)                              # lines that bound something
        gn = np.sqrt(gn2)
        safe = np.where(live, gn2, 1.0)
        foot = -np.where(live, C, 0.0)[:, :, None] * Gm / safe[:, :, None]                       # (p, R, 2)
        d = np.where(live[:, :, None], np.stack([-Gm[..., 1], Gm[..., 0]], axis=2) / np.sqrt(safe)[:, :, None], 0.0)
        Cq = np.where(np.isfinite(C), C, np.finfo(float).max)          # padded rows always hold
        a = Cq[:, None, :] + np.einsum("prj,pqj->prq", foot, Gm)       # line r's foot against row q
        b = np.einsum("prj,pqj->prq", d, Gm)                           # and the slope along line r
        tiny = DISC_ROUNDING * gn[:, None, :]
        pos, neg = b > tiny, b < -tiny
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # padded rows: ±inf, never binding
            t = -a / np.where(pos | neg, b, 1.0)
        lo = np.max(np.where(pos, t, -np.inf), axis=2)
        hi = np.min(np.where(neg, t, np.inf), axis=2)
        parallel_ok = np.all((pos | neg) | (a >= -eps), axis=2)
        ok = live & parallel_ok & (lo <= hi + eps)
        s_near = np.where(ok, np.clip(0.0, lo, hi), 0.0)
        dist2 = np.einsum("prj,prj->pr", foot, foot) + s_near ** 2
        good = ok & (dist2 <= 1.0 + DISC_ROUNDING)
        out[rr] = np.any(good, axis=1)
        if witness:
            best = np.argmin(np.where(good, dist2, np.inf), axis=1)
            pick = np.arange(rr.size)
            where[rr] = foot[pick, best] + s_near[pick, best, None] * d[pick, best]
    return (out, where) if witness else out


def disc_hits_polygon_lazy(c: np.ndarray, g: np.ndarray, slack: float = 0.0, start: int = 16) -> np.ndarray:
    """:func:`disc_hits_polygon` for many lines, by cutting planes (exact; same arguments and answer).

    Each point starts from its ``start`` lines most violated at the centre;
    the exact test on those lines either misses (then the whole polygon,
    a subset, misses too) or gives the polygon's point nearest the centre,
    which is checked against every line: no line violated is a hit, else
    the ``start`` most violated lines join the subset and the test repeats.
    Each round adds a violated line, so it ends; typically in a few rounds
    of ``O(K²)`` instead of one of ``O(R²)``.
    """
    c = np.asarray(c, dtype=float)
    g = np.asarray(g, dtype=float)
    P, R = c.shape
    if R <= 2 * start:
        return disc_hits_polygon(c, g, slack)
    cs = c + slack
    fin = np.isfinite(cs)
    eps = DISC_ROUNDING * max(1.0, float(np.max(np.abs(cs[fin]), initial=1.0)))
    gn = np.maximum(np.linalg.norm(g, axis=2), TINY)
    # padded with one always-true line (index R) so that subsets can be rectangular
    cpad = np.concatenate([c, np.full((P, 1), np.inf)], axis=1)
    gpad = np.concatenate([g, np.zeros((P, 1, 2))], axis=1)
    with np.errstate(invalid="ignore"):
        score = np.where(fin, cs / gn, np.inf)                         # signed distance of the centre to each line
    S = np.argsort(score, axis=1, kind="stable")[:, :start]
    out = np.zeros(P, dtype=bool)
    todo = np.arange(P)
    while todo.size:
        Sc = np.take_along_axis(cpad[todo], S, axis=1)
        Sg = np.take_along_axis(gpad[todo], S[:, :, None], axis=1)
        hit, tau = disc_hits_polygon(Sc, Sg, slack, witness=True)
        with np.errstate(invalid="ignore"):
            val = np.where(fin[todo], cs[todo] + np.einsum("prj,pj->pr", g[todo], tau), np.inf)
        viol = val < -eps
        done = ~hit | ~np.any(viol, axis=1)
        out[todo[done]] = hit[done]
        keep = ~done
        if not keep.any():
            break
        order = np.argsort(np.where(viol[keep], val[keep] / gn[todo[keep]], np.inf), axis=1, kind="stable")[:, :start]
        fresh = np.where(np.take_along_axis(viol[keep], order, axis=1), order, R)
        todo, S = todo[keep], np.concatenate([S[keep], fresh], axis=1)
    return out


def _qualify(G: np.ndarray, mu: float, zones: list, q: float, scale: float, rule: str, be, M: int,
             tol: Tolerances, prims: np.ndarray | None = None, stacked: tuple | None = None) -> np.ndarray:
    """Which points (force maps ``G`` ``(p, d, 3)``) qualify for one contact; shape (p,) bool.

    ``prims`` (their pyramid primitives ``(p, E, d)``) and ``stacked``
    (:func:`_stacked` of ``zones``) may be passed when already known.
    """
    p = G.shape[0]
    if not zones:
        return np.ones(p, dtype=bool)
    thr = q - zone_slack(scale, tol)
    prims = pyramid_primitives(G, mu, M) if prims is None else prims          # (p, E, d)
    A_all, starts = _stacked(zones) if stacked is None else stacked
    S = prims @ A_all.T >= thr                                # (p, M, R_total): one product with every zone's rows
    if rule == "paper":
        return np.any(np.all(S, axis=2), axis=1)
    # edge e of point j lies in zone z when all of z's rows hold: one reduceat over the zones' column blocks
    in_zone = np.logical_and.reduceat(S, starts, axis=2)     # (p, M, Z)
    ok = np.all(np.any(in_zone, axis=1), axis=1)
    if rule == "primitive":
        return ok
    if be.exact_circular:  # the backend decides the exact circular cones
        return np.all(be.cone_zone_hits(G, mu, zones, q, scale, tol), axis=1)
    # rule cone in closed form: per (point, zone), a disc against the zone's lines (module docstring)
    slack = zone_slack(scale, tol)
    cn = G[:, :, 0] @ A_all.T - q                                      # (p, R_total)
    gt = mu * np.matmul(np.swapaxes(G[:, :, 1:], 1, 2), A_all.T).transpose(0, 2, 1)  # (p, R_total, 2)
    gnorm = np.linalg.norm(gt, axis=2)
    miss = np.logical_or.reduceat(cn + gnorm < -slack, starts, axis=1)  # a line no point of the disc satisfies
    easy = np.any(in_zone, axis=1)                                      # (p, Z): a pyramid edge is in the zone
    decided = miss | easy
    hit = easy & ~miss
    ok = np.all(hit | ~decided, axis=1)                                 # no zone missed yet
    stops = np.append(starts[1:], A_all.shape[0])
    for z in range(len(zones)):
        h = np.flatnonzero(ok & ~decided[:, z])
        if h.size == 0:
            continue
        c, g = cn[h, starts[z]:stops[z]], gt[h, starts[z]:stops[z]]
        active = (c - gnorm[h, starts[z]:stops[z]]) < slack             # lines not satisfied on the whole disc
        width = max(int(active.sum(axis=1).max(initial=0)), 1)
        order = np.argsort(~active, axis=1, kind="stable")[:, :width]
        keep = np.take_along_axis(active, order, axis=1)
        cc = np.where(keep, np.take_along_axis(c, order, axis=1), np.inf)
        gg = np.where(keep[:, :, None], np.take_along_axis(g, order[:, :, None], axis=1), 0.0)
        ok[h] = disc_hits_polygon_lazy(cc, gg, slack)
    return ok


def _stacked(zones: list) -> tuple:
    """All zones' rows stacked ``(R_total, d)`` and each zone's first row ``(Z,)`` (for ``reduceat``)."""
    sizes = np.array([A.shape[0] for A in zones])
    return np.concatenate(zones, axis=0), np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.intp)


def compute_icrs_3d(obj: Object3D, grasp, *, fraction: float = 0.5, rule: str = "primitive", backend="hull",
                    basis="auto", mu: float | None = None, tol: Tolerances = DEFAULT, allow_unreachable: bool = False,
                    cone_edges: int = DEFAULT_CONE_EDGES, min_quality: float | None = None, redundant: bool = False,
                    torque_length: float | None = None) -> IcrResult3D:
    """:func:`icr_opt.icr.compute_icrs` on a 3D object (its options, in its order; ``basis`` ``"auto"`` or
    ``"relative"``, the one basis of a 3D object): an :class:`IcrResult3D` whose ``quality`` is the pyramid's
    ``Q_0`` and whose regions hold mesh vertices; ``redundant`` flags on the pyramids, by the ``hull`` backend."""
    return grow_regions(obj, grasp, MESH_PARTS, fraction=fraction, rule=rule, backend=backend, basis=basis, mu=mu,
                        tol=tol, allow_unreachable=allow_unreachable, cone_edges=cone_edges,
                        min_quality=min_quality, redundant=redundant, torque_length=torque_length)


def _mesh_tests(obj: Object3D, s, rule: str, tol: Tolerances) -> list:
    """The zone test of each contact on a mesh (:class:`~icr_opt.icr_zones.SurfaceParts`): :func:`_qualify` on
    the vertices the breadth-first growth asks for, their force maps and pyramids read from the link's caches."""
    cs = s.contact_set
    # a frictionless cone is its one ray: the cone rule is the primitive rule
    rule_used = "primitive" if s.mu == 0 and rule == "cone" else rule
    soft = getattr(cs, "torsion", None)  # soft fingers (the object's torsion): 2M primitives per contact
    if soft is not None and rule_used == "cone":
        raise InputError("rule 'cone' has no zone test for soft fingers yet (their exact sets); use 'primitive' or"
                         " 'paper'", field="rule")
    torque_length, M = s.basis.torque_length, cs.cone_edges
    tests = []
    for c, (link, _) in enumerate(s.grasp.pairs()):
        G_all = lazy_force_maps(obj, link, torque_length)      # (V, d, 3) rows on demand, cached on the object
        if soft is None:
            P_all = lazy_pyramids(obj, link, s.mu, M, torque_length)  # (V, E, d), the rows the growth tests
        else:  # every vertex's soft primitives with the contact's torsion, the contact set's own rows (V, 2E, d)
            from .soft_finger import moment_maps, soft_primitives

            pyr = link_pyramids(obj, link, s.mu, M, torque_length)
            Gm = moment_maps(obj, [(link, j) for j in range(len(pyr))], torque_length)
            P_all = soft_primitives(pyr, Gm, np.full(len(pyr), float(soft[c])))
        stacked = _stacked(s.zones[c]) if s.zones[c] else None

        def qualify(js, c=c, G_all=G_all, P_all=P_all, stacked=stacked):
            G = G_all[js] if rule_used == "cone" else np.empty((len(js), 0, 3))  # only the cone rule reads G
            return _qualify(G, s.mu, s.zones[c], s.q, s.scale, rule_used, s.backend, M, tol, P_all[js], stacked)

        tests.append((qualify, False))
    return tests


#: The mesh's parts of :func:`icr_opt.icr_zones.grow_regions`.
MESH_PARTS = SurfaceParts(_mesh_tests, lambda fields, s: IcrResult3D(*fields, cone_edges=s.contact_set.cone_edges))
