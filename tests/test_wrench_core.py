"""One wrench core for contours and surfaces (``icr_opt.wrench``): one contact set, one cache of per-link tables."""

from __future__ import annotations

import numpy as np
import pytest

import icr_opt
from icr_opt.contacts import grasp_contacts
from icr_opt.wrench import ContactSet, gather_rows, link_primitive_wrenches, link_wrench_maps, primitive_wrenches

pytest.importorskip("trimesh")
from icr_opt.wrench3d import (  # noqa: E402
    ContactSet3D,
    force_maps,
    link_force_maps,
    link_pyramids,
    pyramid_primitives,
)


def test_one_contact_set_class_says_what_each_cone_model_needs():
    assert ContactSet3D is ContactSet
    rng = np.random.default_rng(3)
    contour = ContactSet(rng.normal(size=(3, 4, 2)), np.full(3, 0.5))
    surface = ContactSet(rng.normal(size=(3, 7, 3)), np.full(3, 0.5), 6)
    frictionless = ContactSet(surface.G, np.zeros(3), 6)
    assert (contour.tangent_dim, contour.edges, contour.exact_primitives, contour.degenerate_hull) == (1, 2, True, False)
    assert (surface.tangent_dim, surface.edges, surface.exact_primitives, surface.degenerate_hull) == (2, 6, False, True)
    assert (frictionless.edges, frictionless.exact_primitives) == (1, True)
    assert np.array_equal(contour.primitives, primitive_wrenches(contour.G, contour.mu))
    assert np.array_equal(surface.primitives, pyramid_primitives(surface.G, surface.mu, 6))
    assert surface.points.shape == (18, 7) and np.array_equal(surface.points[6], surface.primitives[1, 0])
    assert np.array_equal(frictionless.points, surface.G[:, :, 0])  # the normal ray alone


@pytest.mark.parametrize("name", ["paper_ex2", "hinged_3d"])
def test_a_grasps_rows_are_the_cached_link_tables_rows(name):
    obj = icr_opt.load_object(name)
    pairs = [(obj.n_links - 1, 5), (0, 3), (obj.n_links - 1, 0), (0, 11)]
    cs, basis = grasp_contacts(obj, pairs, mu=0.4)
    for c, (link, j) in enumerate(pairs):
        if getattr(obj, "space_dim", 2) == 3:
            table = link_force_maps(obj, link, basis.torque_length)
            assert np.array_equal(cs.primitives[c], link_pyramids(obj, link, 0.4)[j])
        else:
            table = link_wrench_maps(obj, link, basis)
            assert np.array_equal(cs.primitives[c], link_primitive_wrenches(obj, link, basis, 0.4)[j])
        assert np.array_equal(cs.G[c], table[j])
    assert np.array_equal(cs.mu, np.full(4, 0.4))


def test_gather_rows_keeps_grasp_order_and_asks_each_link_once():
    asked = []
    tables = {0: np.arange(10.0)[:, None] * [1.0, -1.0], 2: np.arange(10.0, 20.0)[:, None] * [1.0, 2.0]}

    def table(link):
        asked.append(link)
        return tables[link]

    rows = gather_rows(np.array([[2, 1], [0, 4], [2, 7], [0, 0]]), table, (2,))
    assert rows.tolist() == [[11, 22], [4, -4], [17, 34], [0, 0]]
    assert sorted(asked) == [0, 2]
    assert gather_rows(np.zeros((0, 2), dtype=int), table, (3, 2)).shape == (0, 3, 2)


def test_surface_tables_are_cached_once_and_shared_with_another_friction():
    obj = icr_opt.load_object("hinged_3d")
    G = link_force_maps(obj, 1, 2.0)
    assert link_force_maps(obj, 1, 2.0) is G and not G.flags.writeable
    mesh = obj.links[1]
    assert np.array_equal(G, force_maps(obj, 1, mesh.vertices, mesh.normals, 2.0))
    P = link_pyramids(obj, 1, 0.9, 6, 2.0)
    assert np.array_equal(P, pyramid_primitives(G, 0.9, 6))
    other = obj.with_friction(0.9)
    assert link_force_maps(other, 1, 2.0) is G  # the geometry's tables go with the object
    assert link_pyramids(other, 1, 0.9, 6, 2.0) is P  # keyed by their friction: shared too
    assert not np.array_equal(link_pyramids(other, 1, 0.3, 6, 2.0), P)
    assert obj.transformed(scale=2.0)._cache == {}  # another geometry: nothing shared
