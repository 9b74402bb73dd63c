"""URDF objects are our 3D objects: a posed URDF and the same object written in our JSON agree.

Each case is written twice by the test: as a URDF (origins with rpy, revolute,
continuous, prismatic and fixed joints, mesh and primitive geometry) and as
``"dim": 3`` JSON whose inline meshes the test poses itself (its own forward
kinematics: ``R = Rz(yaw) Ry(pitch) Rx(roll)``, Rodrigues about the axis).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import icr_opt
from icr_opt.cli import main
from icr_opt.errors import InputError

trimesh = pytest.importorskip("trimesh")
pytest.importorskip("yourdfpy")
Rotation = pytest.importorskip("scipy.spatial.transform").Rotation


def _pose(xyz, rpy) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()   # extrinsic x, y, z: Rz Ry Rx
    T[:3, 3] = xyz
    return T


def _shape(kind, p):
    """(vertices, faces, URDF geometry XML) of a geometry in its own frame."""
    if kind == "box":
        m = trimesh.creation.box(extents=p["size"])
        return m.vertices, m.faces, f'<box size="{" ".join(map(str, p["size"]))}"/>'
    if kind == "cylinder":
        m = trimesh.creation.cylinder(radius=p["radius"], height=p["length"], sections=32)
        return m.vertices, m.faces, f'<cylinder radius="{p["radius"]}" length="{p["length"]}"/>'
    if kind == "sphere":
        m = trimesh.creation.icosphere(subdivisions=2, radius=p["radius"])
        return m.vertices, m.faces, f'<sphere radius="{p["radius"]}"/>'
    V, F = p["vertices"], p["faces"]  # a mesh file the test writes (OBJ), with a scale
    return V * np.asarray(p["scale"]), F, f'<mesh filename="{p["file"]}" scale="{" ".join(map(str, p["scale"]))}"/>'


def _octahedron(tmp_path, name="part.obj"):
    V = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1.0]])
    F = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    (tmp_path / "meshes").mkdir(exist_ok=True)
    (tmp_path / "meshes" / name).write_text("".join(f"v {x} {y} {z}\n" for x, y, z in V)
                                            + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in F))
    return {"vertices": V, "faces": F, "file": f"meshes/{name}"}


def _write(tmp_path, name, links, joints, q, friction=0.5):
    """The URDF file and the equivalent object JSON; returns their paths.

    links: ``{name: [(kind, params, xyz, rpy, collision?), ...]}`` in file order;
    joints: ``[(name, type, parent, child, xyz, rpy, axis), ...]``.
    """
    xml = [f'<robot name="{name}">']
    for ln, geoms in links.items():
        xml.append(f'<link name="{ln}">')
        for kind, p, xyz, rpy, coll in geoms:
            tag = "collision" if coll else "visual"
            xml.append(f'<{tag}><origin xyz="{" ".join(map(str, xyz))}" rpy="{" ".join(map(str, rpy))}"/>'
                       f"<geometry>{_shape(kind, p)[2]}</geometry></{tag}>")
        xml.append("</link>")
    for jn, jt, par, ch, xyz, rpy, axis in joints:
        xml.append(f'<joint name="{jn}" type="{jt}"><parent link="{par}"/><child link="{ch}"/>'
                   f'<origin xyz="{" ".join(map(str, xyz))}" rpy="{" ".join(map(str, rpy))}"/>'
                   f'<axis xyz="{" ".join(map(str, axis))}"/><limit lower="-1" upper="1" effort="1" velocity="1"/>'
                   "</joint>")
    xml.append("</robot>")
    (tmp_path / f"{name}.urdf").write_text("\n".join(xml))
    # our JSON: forward kinematics by hand, fixed children merged after the parent's own geometry
    pose, owner, parts, jdata = {}, {}, [], []
    root = next(iter(links))
    pose[root], owner[root] = np.eye(4), 0
    parts.append([])

    def visit(ln):
        for kind, p, xyz, rpy, coll in links[ln]:
            if not coll and any(g[4] for g in links[ln]):
                continue  # collision geometry wins over visual
            V, F, _ = _shape(kind, p)
            T = pose[ln] @ _pose(xyz, rpy)
            parts[owner[ln]].append((np.asarray(V) @ T[:3, :3].T + T[:3, 3], np.asarray(F)))
        for jn, jt, par, ch, xyz, rpy, axis in joints:
            if par != ln:
                continue
            frame = pose[ln] @ _pose(xyz, rpy)
            a = np.asarray(axis, float) / np.linalg.norm(axis)
            M = np.eye(4)
            if jt in ("revolute", "continuous"):
                M[:3, :3] = Rotation.from_rotvec(q.get(jn, 0.0) * a).as_matrix()
            elif jt == "prismatic":
                M[:3, 3] = q.get(jn, 0.0) * a
            pose[ch] = frame @ M
            if jt == "fixed":
                owner[ch] = owner[ln]
            else:
                owner[ch] = len(parts)
                parts.append([])
                j = {"type": "prismatic" if jt == "prismatic" else "revolute", "parent": owner[ln],
                     "axis": (frame[:3, :3] @ a).tolist()}
                if j["type"] == "revolute":
                    j["at"] = frame[:3, 3].tolist()
                jdata.append(j)
            visit(ch)

    visit(root)
    out_links = []
    for k, part in enumerate(parts):
        V = np.concatenate([v for v, _ in part])
        offs = np.cumsum([0] + [len(v) for v, _ in part[:-1]])
        F = np.concatenate([f + o for (_, f), o in zip(part, offs)])
        ld = {"mesh": {"vertices": V.tolist(), "faces": F.tolist()}}
        if k:
            ld["joint"] = jdata[k - 1]
        out_links.append(ld)
    (tmp_path / f"{name}.json").write_text(json.dumps({"dim": 3, "friction": friction, "links": out_links}))
    return tmp_path / f"{name}.urdf", tmp_path / f"{name}.json"


def _laptop(tmp_path):
    links = {"base": [("box", {"size": [0.3, 0.2, 0.02]}, [0, 0, 0.01], [0, 0, 0], True),
                      ("box", {"size": [0.31, 0.21, 0.03]}, [0, 0, 0.01], [0, 0, 0], False)],
             "lid": [("box", {"size": [0.3, 0.2, 0.01]}, [0, 0.1, 0.005], [0.1, 0, 0], True)],
             "logo": [("cylinder", {"radius": 0.03, "length": 0.004}, [0, 0.1, 0.012], [0, 0, 0.4], True)]}
    joints = [("hinge", "revolute", "base", "lid", [0, 0.1, 0.02], [0.2, 0, 0], [1, 0, 0]),
              ("logo_mount", "fixed", "lid", "logo", [0, 0, 0], [0, 0, 0], [1, 0, 0])]
    return _write(tmp_path, "laptop", links, joints, {"hinge": -1.9}), {"hinge": -1.9}


def _toolbox(tmp_path):
    octa = _octahedron(tmp_path)
    links = {"body": [("mesh", dict(octa, scale=[0.2, 0.15, 0.1]), [0, 0, 0], [0, 0.3, 0.2], True)],
             "tray": [("box", {"size": [0.12, 0.1, 0.03]}, [0, 0, 0], [0, 0, 0], True)],
             "knob": [("sphere", {"radius": 0.03}, [0, 0, 0], [0, 0, 0], True),
                      ("box", {"size": [0.01, 0.08, 0.01]}, [0, 0, 0.03], [0.3, 0.2, 0.1], True)]}
    joints = [("slide", "prismatic", "body", "tray", [0.02, 0, 0.1], [0, 0, 0.5], [1, 1, 0]),
              ("turn", "continuous", "tray", "knob", [0, 0, 0.05], [0.4, -0.3, 0.2], [0, 0, 1])]
    q = {"slide": 0.05, "turn": 2.5}
    return _write(tmp_path, "toolbox", links, joints, q), q


def _fc_grasp(obj):
    res = icr_opt.find_fc_grasp(obj, seed=1)
    assert res.grasp is not None
    return res.grasp


@pytest.mark.parametrize("case", [_laptop, _toolbox])
def test_urdf_and_equivalent_json_give_the_same_fc_and_quality_on_both_backends(tmp_path, case):
    (urdf, native), q = case(tmp_path)
    a = icr_opt.load_object(urdf, joint_positions=q)
    b = icr_opt.load_object(native)
    assert a.n_links == b.n_links and a.dim == b.dim
    for La, Lb in zip(a.links, b.links):
        np.testing.assert_allclose(La.vertices, Lb.vertices, atol=1e-12)
        np.testing.assert_allclose(La.normals, Lb.normals, atol=1e-12)
    np.testing.assert_allclose(a.origin, b.origin, atol=1e-12)
    grasp = _fc_grasp(b)
    for backend in ("hull", "conic"):
        ra = icr_opt.analyze_grasp(a, grasp, backend=backend)
        rb = icr_opt.analyze_grasp(b, grasp, backend=backend)
        assert ra.force_closure == rb.force_closure
        assert ra.quality == pytest.approx(rb.quality, abs=1e-9)
    # a grasp that is not FC: the same verdict too
    one = [grasp.pairs()[0]] * 2
    assert not icr_opt.analyze_grasp(a, one).force_closure and not icr_opt.analyze_grasp(b, one).force_closure
    ia, ib = icr_opt.compute_icrs(a, grasp), icr_opt.compute_icrs(b, grasp)
    assert [r.indices.tolist() for r in ia.regions] == [r.indices.tolist() for r in ib.regions]


def test_contacts_may_name_urdf_links_and_fixed_children_name_their_parent(tmp_path):
    (urdf, _), q = _laptop(tmp_path)
    obj = icr_opt.load_object(urdf, joint_positions=q)
    assert obj.link_names == {"base": 0, "lid": 1, "logo": 1}
    p = obj.links[1].vertices[5]
    g = icr_opt.Grasp({"contacts": [{"link": "logo", "point": p.tolist()}, {"link": "base", "index": 3}]}).resolve(obj)
    assert g.pairs() == [(1, 5), (0, 3)]
    with pytest.raises(InputError, match="no link named 'door'"):
        icr_opt.Grasp([{"link": "door", "index": 0}]).resolve(obj)
    # and from a grasp file, as certify reads it
    path = tmp_path / "named.json"
    path.write_text(json.dumps({"contacts": [{"link": "logo", "point": p.tolist()}, {"link": "base", "index": 3}]}))
    assert icr_opt.load_grasp(path, obj).pairs() == [(1, 5), (0, 3)]


def test_solve_then_verify_pass_on_a_posed_urdf(tmp_path, capsys):
    (urdf, _), q = _laptop(tmp_path)
    out = tmp_path / "result.json"
    assert main(["solve", str(urdf), "--joint-positions", "hinge=-1.9", "--out", str(out), "--quiet"]) == 0
    # the same pose from an object file that names the URDF (what a batch job can point at)
    wrapper = tmp_path / "posed.json"
    wrapper.write_text(json.dumps({"urdf": urdf.name, "joint_positions": q, "friction": 0.5}))
    moved = tmp_path / "moved.json"
    moved.write_text(json.dumps({"urdf": urdf.name, "friction": 0.7, "origin": [0, 0, 0.01], "name": "m"}))
    m = icr_opt.load_object(moved)
    assert m.friction == 0.7 and m.origin.tolist() == [0, 0, 0.01] and m.name == "m"
    assert main(["verify", str(wrapper), str(out), "--samples", "20"]) == 0
    assert "guarantee holds on every tested grasp" in capsys.readouterr().out


def _minimal(tmp_path, body: str, name="bad.urdf") -> str:
    path = tmp_path / name
    path.write_text(f'<robot name="r">{body}</robot>')
    return str(path)


BOX = '<collision><geometry><box size="1 1 1"/></geometry></collision>'


@pytest.mark.parametrize("body, words", [
    (f'<link name="a">{BOX}</link><link name="b">{BOX}</link>'
     '<joint name="j" type="floating"><parent link="a"/><child link="b"/></joint>', ["joint 'j'", "floating"]),
    (f'<link name="a">{BOX}</link><link name="b">{BOX}</link>'
     '<joint name="j" type="planar"><parent link="a"/><child link="b"/></joint>', ["joint 'j'", "planar"]),
    (f'<link name="a">{BOX}</link><link name="b">{BOX}</link>'
     '<joint name="j" type="screw"><parent link="a"/><child link="b"/></joint>', ["joint 'j'", "unknown joint type"]),
    (f'<link name="a">{BOX}</link><link name="b">{BOX}</link>'
     '<joint name="j" type="revolute"><parent link="a"/><child link="b"/></joint>'
     '<joint name="k" type="revolute"><parent link="b"/><child link="a"/></joint>', ["cycle"]),
    ('<link name="a"><collision><geometry><mesh filename="missing.obj"/></geometry></collision></link>',
     ["link 'a' collision[0]", "does not exist"]),
    ('<link name="a"><collision><geometry><mesh filename="meshes/open.obj"/></geometry></collision></link>',
     ["link 'a' collision[0]", "not watertight"]),
    (f'<link name="a">{BOX}</link><link name="b"/><link name="c">{BOX}</link>'
     '<joint name="j" type="revolute"><parent link="a"/><child link="b"/></joint>'
     '<joint name="k" type="revolute"><parent link="b"/><child link="c"/></joint>', ["link 'b'", "no geometry"]),
])
def test_bad_urdf_is_one_line_exit_2_naming_file_link_or_joint_and_why(tmp_path, capsys, body, words):
    octa = _octahedron(tmp_path)
    lines = (tmp_path / octa["file"]).read_text().splitlines()
    (tmp_path / "meshes" / "open.obj").write_text("\n".join(lines[:-1]) + "\n")  # one face missing
    path = _minimal(tmp_path, body)
    (tmp_path / "g.json").write_text(json.dumps({"contacts": [[0, 0], [0, 1]]}))
    assert main(["certify", path, str(tmp_path / "g.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and path in err
    for w in words:
        assert w in err


def test_a_contact_on_a_link_without_geometry_and_bad_joint_positions_are_refused(tmp_path):
    path = _minimal(tmp_path, f'<link name="a">{BOX}</link><link name="tip"/>'
                              '<joint name="j" type="revolute"><parent link="a"/><child link="tip"/></joint>')
    obj = icr_opt.load_object(path)
    assert obj.n_links == 1 and obj.link_names["tip"] is None
    with pytest.raises(InputError, match="'tip' has no geometry"):
        icr_opt.Grasp([{"link": "tip", "point": [0, 0, 0]}]).resolve(obj)
    with pytest.raises(InputError, match="no joint named 'nope'"):
        icr_opt.load_object(path, joint_positions={"nope": 1.0})
    with pytest.raises(InputError, match="URDF objects only"):
        icr_opt.load_object("box_3d", joint_positions={"j": 1.0})


def test_the_shipped_laptop_example_loads_posed_with_names_and_surface_samples(tmp_path):
    from icr_opt.urdf import example_urdf

    path = example_urdf()
    assert path.endswith("laptop.urdf")
    open_ = icr_opt.load_object(path)
    closed = icr_opt.load_object(path, joint_positions={"hinge": 1.9})
    assert open_.n_links == closed.n_links == 2 and open_.name == "laptop"
    assert open_.link_names == {"base": 0, "lid": 1, "feet": 0}
    assert open_.links[1].vertices[:, 2].max() > 0.15 > closed.links[1].vertices[:, 2].max()   # the lid closes
    sampled = icr_opt.load_object(path, surface_samples=800)
    assert all(300 < L.size < 1100 for L in sampled.links)
    on_lid = np.array([0.0, 0.11, 0.02]) + 0.1 * np.array([0.0, -np.cos(-1.9), -np.sin(-1.9)])  # its back face
    g = icr_opt.Grasp([{"link": "lid", "point": on_lid.tolist()}]).resolve(sampled)
    assert g.pairs()[0][0] == 1 and g.contacts[0].snap_distance < sampled.links[1].spacing


def test_links_of_our_3d_json_may_have_names_too(tmp_path):
    from icr_opt.io import object_from_dict

    obj = object_from_dict({"dim": 3, "friction": 0.5, "links": [
        {"name": "body", "box": {"extents": [1, 1, 1]}},
        {"name": "lid", "box": {"extents": [1, 1, 0.2], "center": [0, 0, 0.7]},
         "joint": {"type": "revolute", "parent": 0, "at": [0.5, 0, 0.5], "axis": [0, 1, 0]}}]}, "<t>")
    assert obj.link_names == {"body": 0, "lid": 1}
    assert icr_opt.Grasp([{"link": "lid", "index": 2}]).resolve(obj).pairs() == [(1, 2)]
    assert obj.with_friction(0.3).link_names == obj.link_names
    with pytest.raises(InputError, match=r"links\[1\].name"):
        object_from_dict({"dim": 3, "friction": 0.5, "links": [
            {"name": "a", "box": {"extents": [1, 1, 1]}},
            {"name": "a", "box": {"extents": [1, 1, 1]}, "joint": {"type": "prismatic", "parent": 0,
                                                                   "axis": [1, 0, 0]}}]}, "<t>")


@pytest.mark.parametrize("argv, field", [
    (["certify", "box_3d", "--batch", "g.jsonl", "--out", "r.jsonl", "--surface-samples", "100"], "--surface-samples"),
    (["certify", "box_3d", "g.json", "--joint-positions", "a=1"], "joint_positions"),
    (["certify", "box_3d", "g.json", "--joint-positions", "a"], "--joint-positions"),
    (["solve", "box_3d", "--view", "up"], "--view"),
    (["solve", "paper_ex1", "--plot", "x.html"], "--plot"),
    (["solve", "paper_ex1", "--view", "10,20"], "--view"),
])
def test_the_new_flags_refuse_what_they_cannot_do_with_exit_2(tmp_path, monkeypatch, capsys, argv, field):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "g.json").write_text(json.dumps({"contacts": [[0, 0], [0, 1]]}))
    (tmp_path / "g.jsonl").write_text(json.dumps({"id": "a", "grasp": {"contacts": [[0, 0], [0, 1]]}}) + "\n")
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and field in err
