"""3D model: mesh links, normals, neighbours, object JSON, the 3D wrench map (docs/three_d.md)."""

from __future__ import annotations

import importlib.resources
import json

import numpy as np
import pytest

import icr_opt
from icr_opt.cli import main
from icr_opt.errors import InputError
from icr_opt.examples.objects3d import EXAMPLES_3D
from icr_opt.io.objects3d import object3d_from_dict
from icr_opt.mesh import mesh_link
from icr_opt.object3d import Joint3D, Object3D
from icr_opt.wrench3d import force_maps, generalized_wrenches, pyramid_primitives, tangent_frames

trimesh = pytest.importorskip("trimesh")

# Unit right tetrahedron, faces wound outward.
TET_V = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]
TET_F = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]


def _box(extents=(1.0, 1.0, 1.0), center=(0.0, 0.0, 0.0)):
    m = trimesh.creation.box(extents=extents)
    return np.asarray(m.vertices) + np.asarray(center), np.asarray(m.faces)


def test_tetrahedron_normals_are_inward_and_area_weighted():
    L = mesh_link(TET_V, TET_F)
    assert L.volume == pytest.approx(1 / 6)
    assert np.allclose(L.centroid, [0.25, 0.25, 0.25])
    # vertex 0: three faces of equal area on the coordinate planes -> (1, 1, 1)/√3
    assert np.allclose(L.normals[0], np.ones(3) / np.sqrt(3))
    # vertex 1: 0.5·e_z + 0.5·e_y + (√3/2)·(−(1,1,1)/√3) = (−0.5, 0, 0): area weighting matters
    assert np.allclose(L.normals[1], [-1.0, 0.0, 0.0])
    assert np.allclose(L.normals[2], [0.0, -1.0, 0.0])
    assert not L.inward_wound
    assert [sorted(L.neighbours(j).tolist()) for j in range(4)] == [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]]


def test_inward_wound_mesh_still_gets_inward_normals():
    out = mesh_link(TET_V, TET_F)
    flipped = mesh_link(TET_V, [f[::-1] for f in TET_F])
    assert flipped.inward_wound and not out.inward_wound
    assert np.allclose(flipped.normals, out.normals)
    assert flipped.volume == pytest.approx(out.volume)


def test_box_normals_point_into_the_box_and_edges_are_mesh_edges():
    V, F = _box((2.0, 1.0, 1.0))
    L = mesh_link(V, F)
    # every corner normal points from the corner towards the centre
    assert np.all(np.einsum("ij,ij->i", L.normals, -V) > 0)
    assert L.edges.shape == (18, 2)  # 12 box edges + 6 face diagonals
    assert np.array_equal(np.unique(L.edges, axis=0), L.edges)


def test_unreferenced_vertex_degenerate_and_bad_index_faces_are_refused():
    with pytest.raises(InputError, match="belongs to no face"):
        mesh_link(TET_V + [[5, 5, 5]], TET_F)
    with pytest.raises(InputError, match="missing vertex"):
        mesh_link(TET_V, TET_F[:3] + [[1, 2, 7]])
    with pytest.raises(InputError, match="degenerate"):
        mesh_link(TET_V, TET_F[:3] + [[1, 2, 2]])
    with pytest.raises(InputError, match="degenerate"):  # collinear corners: zero area
        mesh_link([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0]], [[0, 1, 2], [0, 1, 3], [1, 2, 3], [0, 2, 3]])


def test_open_and_inconsistent_meshes_are_refused():
    V, F = _box()
    with pytest.raises(InputError, match="watertight"):
        mesh_link(V, F[1:])
    F2 = F.copy()
    F2[0] = F2[0][::-1]
    with pytest.raises(InputError, match="consistently oriented"):
        mesh_link(V, F2)


def test_mesh_files_keep_the_file_vertex_order(tmp_path):
    V, F = _box((1.0, 2.0, 3.0))
    perm = np.random.default_rng(3).permutation(V.shape[0])
    inv = np.argsort(perm)
    Vp, Fp = V[perm], inv[F]  # same solid, vertices listed in another order
    lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in Vp] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in Fp]
    (tmp_path / "box.obj").write_text("\n".join(lines) + "\n")
    trimesh.Trimesh(Vp, Fp, process=False).export(tmp_path / "box.ply")
    trimesh.Trimesh(Vp, Fp, process=False).export(tmp_path / "box.stl")
    for name in ("box.obj", "box.ply"):
        obj = object3d_from_dict({"dim": 3, "friction": 0.5, "links": [{"mesh": name}]}, str(tmp_path / "o.json"),
                                 "o", str(tmp_path))
        assert np.allclose(obj.links[0].vertices, Vp), name
        assert np.array_equal(obj.links[0].faces, Fp), name
    stl = object3d_from_dict({"dim": 3, "friction": 0.5, "links": [{"mesh": "box.stl"}]}, None, "o", str(tmp_path))
    # STL has no vertex list: corners merged, numbered by first appearance in the triangles
    first = list(dict.fromkeys(Fp.ravel().tolist()))
    assert np.allclose(stl.links[0].vertices, Vp[first])


def test_unreadable_mesh_file_is_one_input_error(tmp_path):
    (tmp_path / "bad.obj").write_text("this is not a mesh\n")
    (tmp_path / "o.json").write_text(json.dumps({"dim": 3, "friction": 0.5, "links": [{"mesh": "bad.obj"}]}))
    with pytest.raises(InputError) as exc:
        icr_opt.load_object(tmp_path / "o.json")
    assert "o.json" in str(exc.value) and "links[0].mesh" in str(exc.value)
    (tmp_path / "o2.json").write_text(json.dumps({"dim": 3, "friction": 0.5, "links": [{"mesh": "missing.ply"}]}))
    with pytest.raises(InputError, match="does not exist"):
        icr_opt.load_object(tmp_path / "o2.json")


@pytest.mark.parametrize("data, field, why", [
    ({"links": [{"box": {"extents": [1, 1, 1]}}, {"box": {"extents": [1, 1, 1]},
      "joint": {"type": "revolute", "parent": 0, "at": [0, 0, 0], "axis": [0, 0, 0]}}]}, "links[1].joint.axis", "zero"),
    ({"links": [{"box": {"extents": [1, 1, 1]}}, {"box": {"extents": [1, 1, 1]},
      "joint": {"type": "revolute", "parent": 1, "at": [0, 0, 0], "axis": [0, 0, 1]}}]}, "links[1].joint.parent",
     "earlier"),
    ({"links": [{"box": {"extents": [1, 1, 1]}}, {"box": {"extents": [1, 1, 1]}}]}, "links[1]", "joint"),
    ({"links": [{"box": {"extents": [1, 1, 1]}}], "loops": [{"links": [0, 0]}]}, "loops", "not supported"),
    ({"links": [{"box": {"extents": [1, -1, 1]}}]}, "links[0].box.extents", "positive"),
    ({"links": [{"cylinder": {"radius": 1}}]}, "links[0].cylinder", "height"),
    ({"links": [{"mesh": {"vertices": TET_V + [[1, 1, 1]], "faces": TET_F[:3] + [[1, 2, 4], [2, 3, 4]]}}]},
     "links[0].mesh.faces", "watertight"),
    ({"links": [{"mesh": "x.obj"}]}, "links[0].mesh", "relative"),
])
def test_bad_3d_object_json_names_the_field(data, field, why):
    data = dict({"dim": 3, "friction": 0.5}, **data)
    with pytest.raises(InputError) as exc:
        icr_opt.io.object_from_dict(data, "obj.json")
    msg = str(exc.value)
    assert msg.startswith("obj.json: ") and field in msg and why in msg and "\n" not in msg


def test_primitives_are_closed_and_inline_mesh_matches():
    for kind, spec in [("box", {"extents": [1, 2, 3]}), ("cylinder", {"radius": 0.5, "height": 2, "sections": 12}),
                       ("sphere", {"radius": 1.0, "subdivisions": 1}), ("capsule", {"radius": 0.3, "height": 1})]:
        obj = object3d_from_dict({"dim": 3, "friction": 0.5, "links": [{kind: spec}]})
        L = obj.links[0]
        c = L.vertices.mean(axis=0)
        assert np.all(np.einsum("ij,ij->i", L.normals, c - L.vertices) > 0), kind
        assert np.allclose(obj.origin, L.centroid)
    inline = object3d_from_dict({"dim": 3, "friction": 0.5, "links": [{"mesh": {"vertices": TET_V, "faces": TET_F}}]})
    assert np.allclose(inline.links[0].normals[1], [-1, 0, 0])


def test_subdivision_keeps_original_vertices_and_surface():
    V, F = _box()
    L = mesh_link(V, F)
    S = icr_opt.mesh.subdivide(L, 2)
    assert np.allclose(S.vertices[:8], V)
    assert S.volume == pytest.approx(L.volume)
    assert S.size == 98  # 8 corners + 18 midpoints, then + 72 midpoints of the 72 edges of the first level
    assert S.faces.shape[0] == 16 * F.shape[0]


def test_tangent_frame_is_the_documented_one():
    n = np.array([[0.0, 0.0, 1.0], [0.95, 0.0, np.sqrt(1 - 0.95 ** 2)], [0, -1.0, 0]])
    t1, t2 = tangent_frames(n)
    # n = e_z: a = e_x, t1 = e_z × e_x = e_y, t2 = e_z × e_y = −e_x
    assert np.allclose(t1[0], [0, 1, 0]) and np.allclose(t2[0], [-1, 0, 0])
    # |n_x| ≥ 0.9: a = e_y
    a = np.array([0.0, 1.0, 0.0])
    exp = np.cross(n[1], a) / np.linalg.norm(np.cross(n[1], a))
    assert np.allclose(t1[1], exp) and np.allclose(t2[1], np.cross(n[1], exp))
    for i in range(3):
        assert np.allclose(np.linalg.det(np.stack([n[i], t1[i], t2[i]])), 1.0)


def _rigid(origin=(0.0, 0.0, 0.0)):
    return Object3D((mesh_link(*_box()),), (None,), 0.5, origin)


def test_rigid_wrench_by_hand():
    obj = _rigid()
    p, f = [0.5, 0.1, 0.2], [-1.0, 0.3, 0.2]
    W = generalized_wrenches(obj, 0, [p], [f])[0]
    # p × f = (0.1·0.2 − 0.2·0.3, 0.2·(−1) − 0.5·0.2, 0.5·0.3 − 0.1·(−1))
    assert np.allclose(W, [-1.0, 0.3, 0.2, -0.04, -0.3, 0.25])
    W2 = generalized_wrenches(obj, 0, [p], [f], torque_length=2.0)[0]
    assert np.allclose(W2, [-1.0, 0.3, 0.2, -0.02, -0.15, 0.125])
    shifted = _rigid(origin=(0.5, 0.0, 0.0))  # moments about (0.5, 0, 0): arm (0, 0.1, 0.2)
    assert np.allclose(generalized_wrenches(shifted, 0, [p], [f])[0], [-1.0, 0.3, 0.2, -0.04, -0.2, 0.1])


def _two_links(kind):
    L0 = mesh_link(*_box())
    L1 = mesh_link(*_box(center=(1.6, 0.0, 0.0)))
    joint = Joint3D(kind, 0, [0.0, 2.0, 0.0] if kind == "revolute" else [3.0, 0.0, 0.0],
                    [1.0, 0.0, 0.0] if kind == "revolute" else [0.0, 0.0, 0.0])
    return Object3D((L0, L1), (None, joint), 0.5, [0.0, 0.0, 0.0])


def test_two_link_revolute_wrench_by_hand():
    obj = _two_links("revolute")  # hinge about +y (given as [0, 2, 0]) through (1, 0, 0)
    p, f = [1.5, 0.0, 0.1], [0.0, 0.0, -1.0]
    W = generalized_wrenches(obj, 1, [p], [f])[0]
    # (p − o) × f = (0, 1.5, 0); (p − at) × f = (0.5, 0, 0.1) × (0, 0, −1) = (0, 0.5, 0); y · that = 0.5
    assert np.allclose(W, [0, 0, -1, 0, 1.5, 0, 0.5])
    W0 = generalized_wrenches(obj, 0, [[0.5, 0.0, 0.1]], [f])[0]  # on the root: no joint component
    assert np.allclose(W0, [0, 0, -1, 0, 0.5, 0, 0.0])
    assert np.allclose(generalized_wrenches(obj, 1, [p], [f], torque_length=0.5)[0], [0, 0, -1, 0, 3.0, 0, 1.0])


def test_prismatic_component_is_the_force_along_the_axis():
    obj = _two_links("prismatic")
    W = generalized_wrenches(obj, 1, [[1.5, 0.2, 0.0]], [[2.0, 1.0, 0.0]], torque_length=4.0)[0]
    # (p − o) × f = (0, 0, 1.5·1 − 0.2·2) = (0, 0, 1.1), divided by 4; x · f = 2, not divided
    assert np.allclose(W, [2.0, 1.0, 0.0, 0.0, 0.0, 1.1 / 4, 2.0])


def test_force_maps_and_pyramid_edges_follow_the_frame():
    obj = _two_links("revolute")
    L = obj.links[1]
    G = force_maps(obj, 1, L.vertices[:3], L.normals[:3])
    t1, t2 = tangent_frames(L.normals[:3])
    for j in range(3):
        assert np.allclose(G[j, :, 0], generalized_wrenches(obj, 1, L.vertices[j:j + 1], L.normals[j:j + 1])[0])
        assert np.allclose(G[j, :, 2], generalized_wrenches(obj, 1, L.vertices[j:j + 1], t2[j:j + 1])[0])
    P = pyramid_primitives(G, 0.5, 6)
    ang = 2 * np.pi * 4 / 6
    f = L.normals[1] + 0.5 * (np.cos(ang) * t1[1] + np.sin(ang) * t2[1])
    assert np.allclose(P[1, 4], generalized_wrenches(obj, 1, L.vertices[1:2], f[None, :])[0])


def test_rigid_motion_moves_wrenches_covariantly():
    obj = _rigid()
    R = trimesh.transformations.rotation_matrix(0.7, [1, 2, 3])[:3, :3]
    moved = obj.transformed(R, [0.3, -1.0, 2.0])
    p, f = obj.links[0].vertices[5], np.array([0.2, -0.4, 1.0])
    W = generalized_wrenches(obj, 0, [p], [f])[0]
    Wm = generalized_wrenches(moved, 0, [moved.links[0].vertices[5]], [R @ f])[0]
    assert np.allclose(Wm[:3], R @ W[:3]) and np.allclose(Wm[3:], R @ W[3:])
    assert np.allclose(moved.links[0].normals, obj.links[0].normals @ R.T)


def test_builtin_3d_examples_load_and_are_listed(capsys):
    for name in EXAMPLES_3D:
        obj = icr_opt.load_object(name)
        assert obj.name == name and obj.dim == 5 + obj.n_links
        assert all(L.size >= 100 for L in obj.links)
    assert main(["examples"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in EXAMPLES_3D)


def test_dim_2_is_accepted_and_other_dims_refused():
    data = json.loads((importlib.resources.files("icr_opt.examples") / "rigid_box.json").read_text())
    assert icr_opt.io.object_from_dict(dict(data, dim=2)).dim == icr_opt.io.object_from_dict(data).dim
    with pytest.raises(InputError, match="dim must be 2 or 3"):
        icr_opt.io.object_from_dict(dict(data, dim=4), "x.json")


def test_vertices_inside_another_link_are_unreachable():
    obj = icr_opt.load_object("drawer_3d")  # cabinet x in [-0.5, 0.5]; drawer x in [0.3, 0.9]
    V = obj.links[1].vertices
    deep = V[:, 0] < 0.5 - 1e-6
    assert np.array_equal(~obj.reachable(1), deep)
    assert np.all(obj.buried_in(1)[deep] == 0) and np.all(obj.buried_in(1)[~deep] == -1)
    C = obj.links[0].vertices  # the cabinet's front face is covered where the drawer passes through it
    covered = (C[:, 0] > 0.5 - 1e-9) & (np.abs(C[:, 1]) < 0.35 - 1e-9) & (np.abs(C[:, 2]) < 0.2 - 1e-9)
    assert np.array_equal(~obj.reachable(0), covered)
    j = int(np.flatnonzero(deep)[0])
    with pytest.raises(InputError, match="lies inside link 0"):
        icr_opt.grasp.check_reachable(obj, icr_opt.Grasp([(1, j)]).resolve(obj))


def test_winding_number_and_surface_distance_on_a_box():
    L = mesh_link(*_box((2.0, 2.0, 2.0)))
    P = np.array([[0, 0, 0], [0.99, 0, 0], [1.01, 0, 0], [0.3, -0.9, 0.2], [3, 3, 3]], dtype=float)
    assert L.contains(P).tolist() == [True, True, False, True, False]
    assert np.allclose(L.surface_distance(P), [1.0, 0.01, 0.01, 0.1, np.sqrt(12)])
    inv = mesh_link(L.vertices, L.faces[:, ::-1])
    assert inv.contains(P).tolist() == [True, True, False, True, False]


def _frame_by_hand(n):
    """docs/three_d.md: a = e_x unless |n_x| ≥ 0.9, then e_y; t₁ = n × a / ‖n × a‖; t₂ = n × t₁."""
    a = np.array([0.0, 1.0, 0.0]) if abs(n[0]) >= 0.9 else np.array([1.0, 0.0, 0.0])
    t1 = np.cross(n, a)
    t1 /= np.linalg.norm(t1)
    return t1, np.cross(n, t1)


def _edges_by_hand(n, mu, m):
    """The pyramid's m edge forces n + μ (cos θ_j t₁ + sin θ_j t₂), θ_j = 2πj/m; shape (m, 3)."""
    t1, t2 = _frame_by_hand(n)
    theta = 2 * np.pi * np.arange(m) / m
    return n[None, :] + mu * (np.cos(theta)[:, None] * t1[None, :] + np.sin(theta)[:, None] * t2[None, :])


def test_pyramid_primitives_are_the_documented_edges_and_span_the_friction_cone():
    """The 3D primitive wrenches, against the design computed here from scratch: each edge force is
    n + μ (cos θ_j t₁ + sin θ_j t₂) (rigid object about the origin: wrench [f, p × f]), with unit normal
    component, tangential part of length μ, and the tangential parts spread over the tangent plane (rank 2,
    summing to 0, pairwise μ² cos(θ_j − θ_k)): a pyramid built from t₁ twice would lie in a plane."""
    obj = _rigid()
    rng = np.random.default_rng(0)
    normals = [[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.95, 0.0, np.sqrt(1 - 0.95 ** 2)], [0.9, np.sqrt(0.19), 0.0],
               [0.6, -0.8, 0.0], [0.0, -1.0, 0.0]] + rng.normal(size=(4, 3)).tolist()
    N = np.array(normals) / np.linalg.norm(normals, axis=1)[:, None]
    P = rng.uniform(-0.5, 0.5, size=N.shape)
    G = force_maps(obj, 0, P, N)
    for mu in (0.3, 1.0):
        for m in (3, 4, 8):
            W = pyramid_primitives(G, mu, m)
            assert W.shape == (len(N), m, 6)
            for c, (p, n) in enumerate(zip(P, N)):
                f = _edges_by_hand(n, mu, m)
                np.testing.assert_allclose(W[c, :, :3], f, atol=1e-12)
                np.testing.assert_allclose(W[c, :, 3:], np.cross(p[None, :], f), atol=1e-12)
                tang = W[c, :, :3] - n[None, :]
                np.testing.assert_allclose(W[c, :, :3] @ n, 1.0, atol=1e-12)
                np.testing.assert_allclose(np.linalg.norm(tang, axis=1), mu, rtol=1e-12)
                np.testing.assert_allclose(tang @ n, 0.0, atol=1e-12)
                assert np.linalg.matrix_rank(tang, tol=1e-6 * mu) == 2
                np.testing.assert_allclose(tang.sum(axis=0), 0.0, atol=1e-12)
                theta = 2 * np.pi * np.arange(m) / m
                np.testing.assert_allclose(tang @ tang.T, mu ** 2 * np.cos(theta[:, None] - theta[None, :]),
                                           atol=1e-12)


def test_contact_set_primitives_of_mesh_vertices_are_the_documented_pyramids():
    """The same edges through the public contact-set path (cached link pyramids) on box_3d's own vertices."""
    obj = icr_opt.load_object("box_3d")
    L = obj.links[0]
    pairs = [(0, j) for j in range(0, L.size, max(1, L.size // 12))]
    for mu, m in ((0.5, 8), (0.8, 5)):
        cs = icr_opt.wrench3d.contact_set_3d(obj, pairs, mu, 1.0, m)
        pts = cs.points.reshape(len(pairs), m, -1)
        for c, (_, j) in enumerate(pairs):
            f = _edges_by_hand(L.normals[j], mu, m)
            np.testing.assert_allclose(pts[c, :, :3], f, atol=1e-12)
            np.testing.assert_allclose(pts[c, :, 3:6], np.cross(L.vertices[j] - obj.origin, f), atol=1e-12)
