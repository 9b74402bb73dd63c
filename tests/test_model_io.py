"""Objects and grasps: link builders, JSON loading and input validation (docs/concepts.md).

A JSON object with a duplicate key is bad input (``json`` would keep the last value silently); an
oversized file is refused from its size, before it is read, and a stream without a size at the limit.
"""

from __future__ import annotations

import copy
import json
import math
import os
import threading

import numpy as np
import pytest

import icr_opt
import icr_opt.io
from icr_opt import InputError, link_from_ellipse, link_from_points, link_from_polygon, load_grasp, load_object
from icr_opt.cli import main
from icr_opt.io import MAX_JSON_BYTES, parse_json, read_json


def run(capsys, argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err

SQUARE_POINTS = [[0, 0], [1, 0], [2, 0], [2, 1], [2, 2], [1, 2], [0, 2], [0, 1]]
_r = 1 / math.sqrt(2)
SQUARE_NORMALS = [[_r, _r], [0, 1], [-_r, _r], [-1, 0], [-_r, -_r], [0, -1], [_r, -_r], [1, 0]]


def _valid_object():
    return {
        "name": "three kinds",
        "description": "one link of each kind",
        "friction": 0.4,
        "joints": [[0, 0], [2, 1], [4, 1], [6, 0]],
        "links": [
            {"points": SQUARE_POINTS, "normals": SQUARE_NORMALS},
            {"polygon": [[1.5, 0], [4.5, 0], [4.5, 2], [1.5, 2]], "spacing": 0.5},
            {"ellipse": {"center": [5, 0.5], "axes": [1.5, 0.5], "angle": 0.3}, "samples": 40},
        ],
    }


def _write(tmp_path, data, name="obj.json"):
    p = tmp_path / name
    p.write_text(data if isinstance(data, str) else json.dumps(data))
    return p


# --- link builders -------------------------------------------------------------------------------

def test_polygon_sampling_either_orientation_gives_inward_unit_normals():
    ccw = [(0, 0), (2, 0), (2, 1), (0, 1)]
    for verts in (ccw, ccw[::-1]):
        L = link_from_polygon(verts, 0.5)
        # edges 2, 1, 2, 1 split into ceil(len / 0.5) = 4, 2, 4, 2 pieces
        assert L.size == 12
        np.testing.assert_allclose(np.linalg.norm(L.normals, axis=1), 1.0)
        centre = np.array([1.0, 0.5])
        assert np.all(np.einsum("ij,ij->i", L.normals, centre - L.points) > 0)
        on_edge = (np.isclose(L.points[:, 0], 0) | np.isclose(L.points[:, 0], 2)
                   | np.isclose(L.points[:, 1], 0) | np.isclose(L.points[:, 1], 1))
        assert on_edge.all()
        # every vertex is a sample and carries the bisector normal
        for v in verts:
            j = int(np.flatnonzero(np.all(np.isclose(L.points, v), axis=1))[0])
            np.testing.assert_allclose(L.normals[j], np.sign(centre - np.asarray(v)) / math.sqrt(2), atol=1e-12)
        # a mid-edge sample has its edge's normal
        j = int(np.flatnonzero(np.all(np.isclose(L.points, [1.0, 0.0]), axis=1))[0])
        np.testing.assert_allclose(L.normals[j], [0, 1], atol=1e-12)


def test_ellipse_samples_lie_on_ellipse_with_inward_normals():
    a, b, th, c = 2.0, 0.7, 0.5, np.array([1.0, -1.0])
    L = link_from_ellipse(c, (a, b), th, samples=64)
    R = np.array([[np.cos(th), np.sin(th)], [-np.sin(th), np.cos(th)]])  # world -> local
    loc = (L.points - c) @ R.T
    np.testing.assert_allclose((loc[:, 0] / a) ** 2 + (loc[:, 1] / b) ** 2, 1.0, atol=1e-12)
    grad = np.stack([loc[:, 0] / a ** 2, loc[:, 1] / b ** 2], axis=1)  # outward, local frame
    nloc = L.normals @ R.T
    grad /= np.linalg.norm(grad, axis=1)[:, None]
    np.testing.assert_allclose(nloc, -grad, atol=1e-12)
    # counter-clockwise: positive signed area
    x, y = L.points[:, 0], L.points[:, 1]
    assert np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0


def test_link_from_points_accepts_clockwise_contours():
    L = link_from_points(SQUARE_POINTS[::-1], SQUARE_NORMALS[::-1])
    assert L.size == 8


def test_nearest_index_reports_distance():
    L = link_from_points(SQUARE_POINTS, SQUARE_NORMALS)
    j, d = L.nearest_index((2.3, 1.1))
    assert j == 3 and d == pytest.approx(math.hypot(0.3, 0.1))


# --- loading valid files -------------------------------------------------------------------------

def test_object_with_every_link_kind_loads(tmp_path):
    obj = load_object(_write(tmp_path, _valid_object()))
    assert obj.n_links == 3 and obj.dim == 5 and obj.friction == 0.4 and obj.name == "three kinds"
    np.testing.assert_allclose(obj.links[0].points, SQUARE_POINTS)
    np.testing.assert_allclose(obj.links[0].normals, SQUARE_NORMALS)
    assert obj.links[1].size == 6 + 4 + 6 + 4  # edges 3, 2, 3, 2 with spacing 0.5
    assert obj.links[2].size == 40
    np.testing.assert_allclose(obj.joints, [[0, 0], [2, 1], [4, 1], [6, 0]])


def test_clockwise_polygon_loads(tmp_path):
    data = _valid_object()
    data["links"][1]["polygon"] = data["links"][1]["polygon"][::-1]
    obj = load_object(_write(tmp_path, data))
    assert obj.links[1].size == 20


def test_ellipse_defaults(tmp_path):
    data = _valid_object()
    data["links"][2] = {"ellipse": {"center": [5, 0.5], "axes": [1.5, 0.5]}}
    obj = load_object(_write(tmp_path, data))
    assert obj.links[2].size == 100


def test_builtin_examples_load_by_name():
    names = icr_opt.builtin_examples()
    assert {"paper_ex1", "paper_ex2", "paper_ex3", "paper_ex4", "rigid_box", "rigid_ellipse"} <= set(names)
    for name, desc in names.items():
        obj = load_object(name)
        assert obj.joints is None or obj.joints.shape == (obj.n_links + 1, 2)
        assert obj.anchors.shape == (obj.n_links, 2) and 3 <= obj.dim <= obj.n_links + 2
        assert isinstance(desc, str) and desc
    assert load_object("paper_ex4").default_contacts == (2, 1, 0, 2)


def test_unknown_builtin_name_is_input_error():
    with pytest.raises(InputError, match="paper_ex1"):  # the message lists the built-ins
        load_object("no_such_example")


# --- rejected object files: message names the file and the field ---------------------------------

def _mutate(path, value):
    """Return a function that sets data[path...] = value (``_DELETE`` removes the key)."""
    def f(d):
        node = d
        for k in path[:-1]:
            node = node[k]
        if value is _DELETE:
            del node[path[-1]]
        else:
            node[path[-1]] = value
        return d
    return f


_DELETE = object()

BAD_OBJECTS = {
    "missing_friction": (_mutate(["friction"], _DELETE), "friction"),
    "missing_links": (_mutate(["links"], _DELETE), "links"),
    "extra_top_field": (_mutate(["colour"], "red"), "colour"),
    "extra_link_field": (_mutate(["links", 1, "samples"], 10), "links[1]"),
    "polygon_without_spacing": (_mutate(["links", 1, "spacing"], _DELETE), "links[1]"),
    "two_link_kinds": (_mutate(["links", 1, "points"], SQUARE_POINTS), "links[1]"),
    "extra_ellipse_field": (_mutate(["links", 2, "ellipse", "radius"], 1), "links[2].ellipse"),
    "joints_wrong_shape": (_mutate(["joints"], [[0, 0, 0], [1, 1, 1], [2, 2, 2], [3, 3, 3]]), "joints"),
    "joints_count": (_mutate(["joints"], [[0, 0], [1, 1], [2, 2]]), "joints"),
    "points_wrong_shape": (_mutate(["links", 0, "points"], [[0, 0, 1]] * 8), "links[0].points"),
    "normals_count": (_mutate(["links", 0, "normals"], SQUARE_NORMALS[:7]), "links[0].normals"),
    "polygon_wrong_shape": (_mutate(["links", 1, "polygon"], [1, 2, 3, 4]), "links[1].polygon"),
    "points_string": (_mutate(["links", 0, "points", 2], ["a", 0]), "links[0].points"),
    "points_bool": (_mutate(["links", 0, "points", 2], [True, 0]), "links[0].points"),
    "zero_normal": (_mutate(["links", 0, "normals", 1], [0, 0]), "links[0].normals"),
    "non_unit_normal": (_mutate(["links", 0, "normals", 1], [0, 2]), "links[0].normals"),
    "outward_normal": (_mutate(["links", 0, "normals", 1], [0, -1]), "links[0].normals"),
    "too_few_points": (lambda d: (d["links"][0].update(points=[[0, 0], [1, 0]], normals=[[0, 1], [0, 1]]), d)[1],
                       "links[0].points"),
    "collinear_points": (lambda d: (d["links"][0].update(points=[[0, 0], [1, 0], [2, 0]],
                                                         normals=[[0, 1], [0, 1], [0, 1]]), d)[1], "links[0].points"),
    "tiny_negative_friction": (_mutate(["friction"], -1e-9), "friction"),
    "negative_friction": (_mutate(["friction"], -0.5), "friction"),
    "string_friction": (_mutate(["friction"], "0.5"), "friction"),
    "zero_spacing": (_mutate(["links", 1, "spacing"], 0), "links[1].spacing"),
    "tiny_spacing": (_mutate(["links", 1, "spacing"], 1e-300), "links[1].spacing"),  # 10^300 samples
    "negative_axes": (_mutate(["links", 2, "ellipse", "axes"], [1, -1]), "links[2].ellipse.axes"),
    "few_samples": (_mutate(["links", 2, "samples"], 2), "links[2].samples"),
    "float_samples": (_mutate(["links", 2, "samples"], 40.5), "links[2].samples"),
    "overflow_to_inf": (None, "joints"),
    "links_empty": (_mutate(["links"], []), "links"),
    "bad_default_contacts": (_mutate(["default_contacts"], [1, 1]), "default_contacts"),
    "name_not_string": (_mutate(["name"], 3), "name"),
}


@pytest.mark.parametrize("case", sorted(BAD_OBJECTS))
def test_bad_object_file_is_input_error_naming_file_and_field(tmp_path, case):
    fix, field = BAD_OBJECTS[case]
    if case == "overflow_to_inf":  # 1e999 parses to inf without being a JSON constant
        text = json.dumps(_valid_object()).replace('"joints": [[0, 0]', '"joints": [[1e999, 0]')
        assert "1e999" in text
        p = _write(tmp_path, text)
    else:
        p = _write(tmp_path, fix(copy.deepcopy(_valid_object())))
    with pytest.raises(InputError) as info:
        load_object(p)
    msg = str(info.value)
    assert str(p) in msg
    assert field in msg, msg


@pytest.mark.parametrize("literal,field", [("NaN", "friction"), ("Infinity", "joints"), ("-Infinity", "links[0].points")])
def test_json_nan_and_infinity_literals_are_input_errors_naming_the_field(tmp_path, literal, field):
    text = json.dumps(_valid_object())
    if field == "friction":
        text = text.replace('"friction": 0.4', f'"friction": {literal}')
    elif field == "joints":
        text = text.replace('"joints": [[0, 0]', f'"joints": [[{literal}, 0]')
    else:
        text = text.replace('"points": [[0, 0]', f'"points": [[{literal}, 0]')
    assert literal in text
    p = _write(tmp_path, text)
    with pytest.raises(InputError) as info:
        load_object(p)
    msg = str(info.value)
    assert str(p) in msg
    assert field in msg, msg


@pytest.mark.parametrize("text", ["{", "", "[1, 2", '{"friction": 0.5,}', "not json"])
def test_malformed_json_is_input_error_naming_the_file(tmp_path, text):
    p = _write(tmp_path, text)
    with pytest.raises(InputError) as info:
        load_object(p)
    assert str(p) in str(info.value) and "JSON" in str(info.value)


def test_top_level_not_an_object_is_input_error(tmp_path):
    p = _write(tmp_path, "[1, 2, 3]")
    with pytest.raises(InputError, match="must be a JSON object"):
        load_object(p)


def test_missing_file_and_directory_are_input_errors(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        load_object(tmp_path / "absent.json")
    with pytest.raises(InputError):
        load_grasp(tmp_path)


def test_friction_below_zero_rejected_by_model_too():
    L = link_from_points(SQUARE_POINTS, SQUARE_NORMALS)
    for mu in (-1e-12, -1.0, float("nan"), float("inf")):
        with pytest.raises(InputError, match="friction"):
            icr_opt.serial_object([L], [(0, 0), (1, 0)], mu)


# --- grasp files -----------------------------------------------------------------------------------

@pytest.fixture
def obj(tmp_path):
    return load_object(_write(tmp_path, _valid_object()))


def test_grasp_file_with_indices_loads_and_resolves(tmp_path, obj):
    p = _write(tmp_path, {"contacts": [{"link": 0, "index": 3}, {"link": 2, "index": 39}]}, "g.json")
    g = load_grasp(p).resolve(obj)
    assert g.pairs() == [(0, 3), (2, 39)]


def test_grasp_point_snaps_to_nearest_sample_with_distance(tmp_path, obj):
    target = obj.links[2].points[17] + np.array([0.03, -0.04])
    p = _write(tmp_path, {"contacts": [{"link": 0, "point": [2.2, 1.1]},
                                       {"link": 2, "point": target.tolist()}]}, "g.json")
    g = load_grasp(p).resolve(obj)
    # (2.2, 1.1) is nearest to the square's sample (2, 1), index 3: distance sqrt(0.04 + 0.01)
    assert g.pairs()[0] == (0, 3)
    assert g.contacts[0].snap_distance == pytest.approx(math.sqrt(0.05))
    d = np.linalg.norm(obj.links[2].points - target, axis=1)
    assert g.pairs()[1] == (2, int(np.argmin(d)))
    assert g.contacts[1].snap_distance == pytest.approx(d.min())
    row = g.to_dict(obj)["contacts"][0]
    assert row["snap_distance"] == pytest.approx(math.sqrt(0.05))
    assert row["requested_point"] == [2.2, 1.1]
    assert row["point"] == [2.0, 1.0]


BAD_GRASPS = {
    "missing_contacts": ({"fingers": []}, "contacts"),
    "contacts_not_list": ({"contacts": {"link": 0}}, "contacts"),
    "extra_field": ({"contacts": [{"link": 0, "index": 1, "force": 2}]}, "contacts[0]"),
    "missing_link": ({"contacts": [{"index": 1}]}, "contacts[0]"),
    "both_index_and_point": ({"contacts": [{"link": 0, "index": 1, "point": [0, 0]}]}, "contacts[0]"),
    "neither": ({"contacts": [{"link": 0}]}, "contacts[0]"),
    "float_index": ({"contacts": [{"link": 0, "index": 1.5}]}, "contacts[0].index"),
    "bool_link": ({"contacts": [{"link": True, "index": 1}]}, "contacts[0].link"),
    "point_wrong_shape": ({"contacts": [{"link": 0, "point": [0, 0, 0, 0]}]}, "contacts[0].point"),  # 2 or 3 numbers
    "point_string": ({"contacts": [{"link": 0, "point": ["x", 0]}]}, "contacts[0].point"),
}


@pytest.mark.parametrize("case", sorted(BAD_GRASPS))
def test_bad_grasp_file_is_input_error_naming_file_and_field(tmp_path, case):
    data, field = BAD_GRASPS[case]
    p = _write(tmp_path, data, "g.json")
    with pytest.raises(InputError) as info:
        load_grasp(p)
    assert str(p) in str(info.value) and field in str(info.value), str(info.value)


@pytest.mark.parametrize("contact,field", [({"link": 3, "index": 0}, "contacts[1].link"),
                                           ({"link": -1, "index": 0}, "contacts[1].link"),
                                           ({"link": 2, "index": 40}, "contacts[1].index"),
                                           ({"link": 0, "index": -1}, "contacts[1].index"),
                                           ({"link": 5, "point": [0, 0]}, "contacts[1].link")])
def test_contact_on_missing_link_or_out_of_range_index_is_input_error(tmp_path, obj, contact, field):
    p = _write(tmp_path, {"contacts": [{"link": 0, "index": 0}, contact]}, "g.json")
    g = load_grasp(p)
    with pytest.raises(InputError) as info:
        g.resolve(obj)
    assert str(p) in str(info.value) and field in str(info.value), str(info.value)


def test_grasp_nan_literal_is_input_error_naming_file_and_field(tmp_path):
    p = _write(tmp_path, '{"contacts": [{"link": 0, "point": [NaN, 0]}]}', "g.json")
    with pytest.raises(InputError) as info:
        load_grasp(p)
    assert str(p) in str(info.value) and "contacts[0].point" in str(info.value), str(info.value)


def test_input_error_is_value_error_and_icr_error():
    assert issubclass(InputError, ValueError) and issubclass(InputError, icr_opt.IcrError)


def _triangle_sampled_densely_on_its_base():
    """The triangle (0, 0), (4, 0), (0, 1): 40 samples on its base, one more on each other side.

    Area centroid (4/3, 1/3) (the vertex mean, for a triangle); the sample mean is about (1.91, 0.05).
    """
    base = [[x, 0.0] for x in np.linspace(0.0, 4.0, 41)[:-1]]
    return base + [[4.0, 0.0], [2.0, 0.5], [0.0, 1.0], [0.0, 0.5]]


def _q_about(points, normals, grasp, mu, ref):
    """Q of a rigid planar grasp from scratch: scipy's hull of [f, (p - ref) × f] over the two cone edges."""
    from scipy.spatial import ConvexHull

    W = []
    for _, j in grasp:
        p, n = points[j], normals[j]
        t = np.array([-n[1], n[0]])
        for f in (n + mu * t, n - mu * t):
            W.append([f[0], f[1], (p[0] - ref[0]) * f[1] - (p[1] - ref[1]) * f[0]])
    return float(np.min(-ConvexHull(np.array(W)).equations[:, -1]))


def test_rigid_object_torque_reference_is_the_area_centroid_of_an_unevenly_sampled_triangle():
    """docs/concepts.md §2: without joints, torques are taken about the area centroid, not the mean of the samples
    (which, on this triangle, would move the point to (1.91, 0.05) and Q of the first grasp from 0.229 to 0.267).
    Every way of building a rigid object agrees: the object file, serial_object, tree_object, ArticulatedObject."""
    from icr_opt.model import ArticulatedObject, serial_object, tree_object

    verts = _triangle_sampled_densely_on_its_base()
    data = {"friction": 0.5, "links": [{"polygon": verts, "spacing": 10.0}]}  # every vertex a sample, no others
    from_file = icr_opt.io.object_from_dict(data)
    L = from_file.links[0]
    assert len(L.points) == len(verts)
    centroid = np.array([4.0, 1.0]) / 3
    mean = L.points.mean(axis=0)
    assert np.linalg.norm(mean - centroid) > 0.5
    objects = {"file": from_file, "serial_object": serial_object([L], None, 0.5),
               "tree_object": tree_object([L], 0.5, [-1]), "ArticulatedObject": ArticulatedObject((L,), None, 0.5)}
    grasps = [[(0, 20), (0, 41), (0, 43)], [(0, 10), (0, 30), (0, 41), (0, 43)]]  # (2, 0), (2, 0.5), (0, 0.5), ...
    for how, obj in objects.items():
        np.testing.assert_allclose(obj.origin, centroid, atol=1e-12, err_msg=how)
        if obj.joints is not None:
            np.testing.assert_allclose(obj.joints[0], centroid, atol=1e-12, err_msg=how)
        for g in grasps:
            want = _q_about(L.points, L.normals, g, 0.5, centroid)
            assert abs(want - _q_about(L.points, L.normals, g, 0.5, mean)) > 0.02 * want  # the point matters
            a = icr_opt.analyze_grasp(obj, g)
            assert a.force_closure and a.quality == pytest.approx(want, rel=1e-9), how


@pytest.mark.parametrize("text, key", [
    ('{"friction": 0.5, "friction": 5.0, "joints": [[0, 0], [1, 0]], "links": []}', "friction"),
    ('{"contacts": [{"link": 0, "index": 1, "index": 7}]}', "index"),
    ('{"a": {"b": 1, "b": 1}}', "b"),
])
def test_duplicate_keys_are_bad_input(tmp_path, text, key):
    p = tmp_path / "dup.json"
    p.write_text(text)
    with pytest.raises(InputError, match=f"duplicate key '{key}'") as exc:
        read_json(p)
    assert str(p) in str(exc.value)
    with pytest.raises(ValueError):
        parse_json(text)
    assert parse_json('{"a": 1, "b": {"a": 2}}') == {"a": 1, "b": {"a": 2}}  # the same key in two objects is fine


def test_parse_json_gives_json_loads_values_and_names_the_first_repeated_key():
    """One shared decoder: the values of ``json.loads``, the first key that repeats (in text order) named, and
    ``json.loads``'s own error for a byte-order mark or trailing text."""
    import json

    from icr_opt.io.files import _DuplicateKey

    for text in ['{"id": 3, "grasp": {"contacts": [{"link": 0, "index": 5}]}}', '[1, 2.5, "x", null]', '"s"',
                 '{"a": {"a": {"a": 1}}}', '{}']:
        assert parse_json(text) == json.loads(text)
    for text, key in [('{"a": 1, "b": 2, "b": 3, "a": 4}', "b"), ('{"b": 1, "a": 2, "a": 3, "b": 4}', "a"),
                      ('[{"x": 1}, {"y": 1, "y": 2}]', "y")]:
        with pytest.raises(_DuplicateKey) as exc:
            parse_json(text)
        assert exc.value.args[0] == key
    for text in ["\ufeff{}", "{} x"]:
        with pytest.raises(ValueError) as theirs:
            json.loads(text)
        with pytest.raises(ValueError) as mine:
            parse_json(text)
        assert str(mine.value) == str(theirs.value)


def test_duplicate_key_in_a_grasp_file_exits_2(tmp_path, capsys):
    p = tmp_path / "grasp.json"
    p.write_text('{"contacts": [{"link": 0, "index": 3}, {"link": 0, "index": 40}, {"link": 0, "index": 90, '
                 '"link": 0}]}')
    rc, out, err = run(capsys, ["certify", "rigid_box", p])
    assert rc == 2 and out == "" and "duplicate key 'link'" in err and len(err.strip().splitlines()) == 1


def test_oversized_object_file_fails_fast_on_its_size(tmp_path):
    p = tmp_path / "big.json"
    with open(p, "wb") as fh:  # a sparse 100 MB file: refused from its size, before reading
        fh.truncate(100 * 10 ** 6)
    # the size check's message (a file read first would be refused as "more than ... bytes")
    with pytest.raises(InputError, match=f"file of {100 * 10 ** 6} bytes is above the limit of {MAX_JSON_BYTES}") as exc:
        load_object(p)
    assert str(p) in str(exc.value)
    assert 100 * 10 ** 6 > MAX_JSON_BYTES


def test_limit_applies_to_streams_without_a_size(tmp_path, monkeypatch):
    monkeypatch.setattr(icr_opt.io.files, "MAX_JSON_BYTES", 64)
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    text = '{"contacts": [' + ", ".join(['{"link": 0, "index": 1}'] * 20) + "]}"

    def feed():
        with open(fifo, "w") as fh:
            try:
                fh.write(text)
            except BrokenPipeError:
                pass

    writer = threading.Thread(target=feed, daemon=True)
    writer.start()
    with pytest.raises(InputError, match="limit"):
        load_grasp(fifo)
    writer.join(timeout=10)



@pytest.mark.parametrize("name", ["paper_ex1", "box_3d"])
@pytest.mark.parametrize("bad", [{1, 2}, object()])
def test_a_python_value_that_json_cannot_show_is_still_an_input_error(name, bad):
    """Objects built in Python may hold values JSON cannot write (a set, any object): the readers still refuse
    them with an InputError naming the field (the message shows the value's repr), never a TypeError."""
    if name.endswith("_3d"):
        pytest.importorskip("trimesh")
    from icr_opt.examples.objects3d import EXAMPLES_3D, example_data_3d
    from icr_opt.io import object_from_dict
    from icr_opt.io.objects import builtin_example_text

    data = example_data_3d(name) if name in EXAMPLES_3D else json.loads(builtin_example_text(name))
    data["friction"] = bad
    with pytest.raises(InputError) as info:
        object_from_dict(data)
    assert info.value.field == "friction" and repr(bad)[:20] in str(info.value)
