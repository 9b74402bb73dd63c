"""Contacts anywhere on a mesh surface: evenly spaced surface samples with face normals.

With surface samples a flat face has the same samples however it is
triangulated, so a grasp given by points has the same Q on a box of 12
triangles and on the same box subdivided.
"""

from __future__ import annotations

import json
from collections import deque

import numpy as np
import pytest

import icr_opt
from icr_opt.cli import main
from icr_opt.errors import InputError
from icr_opt.surface_samples import LINK_RADIUS, sample_surface

pytest.importorskip("trimesh")

EXTENTS = [1.0, 0.6, 0.4]
POINTS = [[0.5, 0.1, 0.05], [-0.5, -0.1, -0.05], [0.2, 0.3, 0.1], [-0.2, -0.3, -0.1], [0.1, 0.0, 0.2],
          [-0.1, 0.05, -0.2]]


def _box(subdivisions: int, samples: int | None = 600, mu: float = 0.5):
    link = {"box": {"extents": EXTENTS}, "subdivisions": subdivisions}
    if samples is not None:
        link["surface_samples"] = samples
    return _from_dict({"dim": 3, "friction": mu, "links": [link]})


def _from_dict(data):
    from icr_opt.io import object_from_dict

    return object_from_dict(data, "<test>")


def _grasp(obj):
    return icr_opt.Grasp([{"link": 0, "point": p} for p in POINTS]).resolve(obj)


def test_samples_of_a_flat_face_do_not_depend_on_its_triangulation():
    coarse, fine = _box(0).links[0], _box(3).links[0]
    assert coarse.surface.faces.shape[0] == 12 and fine.surface.faces.shape[0] == 12 * 4 ** 3
    assert coarse.size == fine.size
    np.testing.assert_allclose(coarse.vertices, fine.vertices, atol=1e-12)
    np.testing.assert_array_equal(coarse.normals, fine.normals)
    np.testing.assert_array_equal(coarse.indptr, fine.indptr)
    np.testing.assert_array_equal(coarse.indices, fine.indices)


@pytest.mark.parametrize("backend", ["hull", "conic"])
def test_quality_at_face_points_is_the_same_on_a_box_of_12_triangles_and_subdivided(backend):
    qs = []
    for sub in (0, 2):
        obj = _box(sub)
        res = icr_opt.analyze_grasp(obj, _grasp(obj), backend=backend)
        assert res.force_closure
        qs.append(res.quality)
    assert qs[1] == pytest.approx(qs[0], abs=1e-9)
    # with vertex contacts the two boxes differ: the coarse one has only its 8 corners
    assert _box(0, samples=None).links[0].size == 8


def test_regions_on_coarse_and_fine_meshes_are_the_same_patches():
    areas = []
    for sub in (0, 2):
        obj = _box(sub, samples=300)
        icrs = icr_opt.compute_icrs(obj, _grasp(obj))
        areas.append(icrs.areas(obj))
        assert all(r.size >= 1 for r in icrs.regions)
    np.testing.assert_allclose(areas[0], areas[1], rtol=1e-12)


def test_samples_are_area_uniform_with_inward_face_normals():
    L = _box(0, samples=2000).links[0]
    assert 1800 <= L.size <= 2400
    np.testing.assert_allclose(np.linalg.norm(L.normals, axis=1), 1.0)
    # each sample lies on a face plane of the box and its normal points inward (towards the centre)
    assert np.all(np.einsum("ij,ij->i", L.normals, -L.vertices) > 0)
    half = np.asarray(EXTENTS) / 2
    on_face = np.isclose(np.abs(L.vertices), half, atol=1e-12)
    assert on_face.any(axis=1).all()
    area = 2 * (EXTENTS[0] * EXTENTS[1] + EXTENTS[1] * EXTENTS[2] + EXTENTS[0] * EXTENTS[2])
    assert L.vertex_areas.sum() == pytest.approx(area)
    # count per face pair ∝ its area (a lattice, so within a few rows)
    for axis, face_area in ((2, EXTENTS[0] * EXTENTS[1]), (0, EXTENTS[1] * EXTENTS[2]), (1, EXTENTS[0] * EXTENTS[2])):
        n = np.count_nonzero(np.abs(L.normals[:, axis]) == 1)
        assert n / L.size == pytest.approx(2 * face_area / area, rel=0.12)


def _components(L) -> int:
    seen = np.zeros(L.size, dtype=bool)
    count = 0
    for s in range(L.size):
        if seen[s]:
            continue
        count += 1
        seen[s] = True
        todo = deque([s])
        while todo:
            for j in L.neighbours(todo.popleft()):
                if not seen[j]:
                    seen[j] = True
                    todo.append(j)
    return count


def test_neighbours_cross_face_edges_but_not_a_thin_wall():
    box = _box(0, samples=500).links[0]
    assert _components(box) == 1                     # across the box's edges: one surface
    plate = _from_dict({"dim": 3, "friction": 0.5, "links": [
        {"box": {"extents": [1.0, 1.0, 0.02]}, "surface_samples": 400}]}).links[0]
    assert plate.spacing * LINK_RADIUS > 0.02        # the two sides are within the radius...
    E = plate.edges
    opposite = np.einsum("ij,ij->i", plate.normals[E[:, 0]], plate.normals[E[:, 1]]) < -0.5
    assert not opposite.any()                        # ...and never joined through the plate


def test_point_contacts_snap_to_the_nearest_sample_and_the_cli_takes_surface_samples(tmp_path, capsys):
    obj = _box(0)
    g = _grasp(obj)
    L = obj.links[0]
    for c, p in zip(g.contacts, POINTS):
        d = np.linalg.norm(L.vertices - np.asarray(p), axis=1)
        assert c.index == int(np.argmin(d)) and c.snap_distance == pytest.approx(d.min())
    (tmp_path / "box.json").write_text(json.dumps({"dim": 3, "friction": 0.5, "links": [{"box": {"extents": EXTENTS}}]}))
    (tmp_path / "g.json").write_text(json.dumps({"contacts": [{"link": 0, "point": p} for p in POINTS]}))
    assert main(["certify", str(tmp_path / "box.json"), str(tmp_path / "g.json"), "--surface-samples", "600",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["force_closure"] and out["quality"] == pytest.approx(
        icr_opt.analyze_grasp(obj, g).quality, abs=1e-12)


def test_bad_sample_counts_are_input_errors(tmp_path):
    link = _box(0, samples=None).links[0]
    for n in (0, 3, 2.5, True):
        with pytest.raises(InputError, match="surface_samples"):
            sample_surface(link, n)
    with pytest.raises(InputError, match="links\\[0\\].surface_samples"):
        _from_dict({"dim": 3, "friction": 0.5, "links": [{"box": {"extents": EXTENTS}, "surface_samples": "many"}]})
    with pytest.raises(InputError, match="3D"):
        icr_opt.load_object("paper_ex1", surface_samples=100)


def test_on_a_finely_curved_mesh_the_count_is_about_n_and_spread_by_area():
    """Faces much smaller than the spacing: each holds its area's share of samples on average."""
    ball = _from_dict({"dim": 3, "friction": 0.5, "links": [
        {"sphere": {"radius": 1.0, "subdivisions": 5}, "surface_samples": 3000}]}).links[0]
    assert ball.surface.faces.shape[0] == 20 * 4 ** 5 and 2700 <= ball.size <= 3300
    np.testing.assert_allclose(np.linalg.norm(ball.vertices, axis=1), 1.0, atol=2e-3)   # on the surface
    octant = (ball.vertices > 0) @ np.array([1, 2, 4])
    counts = np.bincount(octant, minlength=8)
    assert counts.min() > 0.8 * ball.size / 8 and counts.max() < 1.2 * ball.size / 8
