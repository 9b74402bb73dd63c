"""Fuzzing the JSON loaders: only IcrError subclasses (or a valid result) come out.

A seeded mutator takes valid object and grasp files and damages them: keys
deleted, duplicated or renamed; values replaced by other types, NaN,
Infinity, huge, tiny or negative numbers, strings, nulls, nested lists;
list items dropped, repeated or swapped; the text truncated or sprinkled
with random bytes.  Each damaged file goes through ``load_object`` /
``load_grasp``.  Acceptable outcomes:

* an :class:`icr_opt.IcrError` (any subclass), or
* success, and then the object is usable: finite coordinates, unit
  normals, at least 3 samples per link, ``n + 1`` joints, finite μ ≥ 0,
  and ``analyze_grasp`` on it answers or raises an IcrError (for a grasp:
  integer links, integer indices or finite 2D points).

Anything else (TypeError, OverflowError, a NumPy warning promoted to an
error, an object with NaN normals) is a failure.  All failures are collected
and reported together with the mutation that produced them.

The targeted tests at the end pin down the individual failure classes the
fuzzer found, so that each can be fixed and checked on its own.
"""

from __future__ import annotations

import copy
import json
import random
import warnings
from pathlib import Path

import numpy as np
import pytest

from icr_opt import ArticulatedObject, Grasp, IcrError, analyze_grasp, link_from_polygon, load_grasp, load_object
from icr_opt.io import grasp_from_dict, object_from_dict

EXAMPLES = Path(__file__).resolve().parent.parent / "icr_opt" / "examples"

N_OBJECT_MUTATIONS = 700
N_GRASP_MUTATIONS = 500


# --------------------------------------------------------------------------- seeds: valid files


def _points_link_doc() -> dict:
    """A link given by explicit samples, so that the 'points'/'normals' branch is fuzzed too."""
    L = link_from_polygon([[2.0, -0.4], [3.0, -0.4], [3.0, 0.4], [2.0, 0.4]], 0.25)
    return {"points": L.points.tolist(), "normals": L.normals.tolist()}


def object_seeds() -> list:
    docs = [json.loads(p.read_text()) for p in sorted(EXAMPLES.glob("*.json")) if not p.name.endswith(".grasp.json")]
    docs.append({
        "name": "mixed",
        "description": "all three link kinds",
        "friction": 0.4,
        "joints": [[0, 0], [1, 0], [2, 0], [3, 0]],
        "links": [
            {"polygon": [[-0.2, -0.3], [1.1, -0.3], [1.1, 0.3], [-0.2, 0.3]], "spacing": 0.1},
            {"ellipse": {"center": [1.5, 0.0], "axes": [0.6, 0.3], "angle": 0.1}, "samples": 40},
            _points_link_doc(),
        ],
        "default_contacts": [2, 1, 2],
    })
    for d in docs:  # keep every load cheap
        for ld in d["links"]:
            if "spacing" in ld:
                ld["spacing"] = max(ld["spacing"], 0.1)
            if "samples" in ld:
                ld["samples"] = min(ld["samples"], 60)
    return docs


def grasp_seeds() -> list:
    return [
        {"contacts": [{"link": 0, "index": 17}, {"link": 0, "index": 80}, {"link": 1, "point": [1.5, 0.25]}]},
        {"name": "g", "description": "x", "contacts": [{"link": 2, "point": [0.5, -1.0]}, {"link": 0, "index": 0}]},
        {"force_closure": True, "quality": 0.2, "grasp": {"contacts": [
            {"link": 0, "index": 255, "point": [-1.0, 0.4], "normal": [1.0, 0.0]},
            {"link": 0, "index": 191, "point": [0.18, 0.5], "normal": [0.0, -1.0]}]}},
    ]


# --------------------------------------------------------------------------- the mutator

KEY_NAMES = ["points", "normals", "polygon", "spacing", "ellipse", "samples", "center", "axes", "angle", "friction",
             "joints", "links", "name", "description", "default_contacts", "contacts", "link", "index", "point",
             "grasp", "", "Points", "x" * 200, "\u00e9", "__proto__"]

NUMBERS = [0, -0.0, -1, 1, 2, 3, 7, 0.5, -0.5, 1e-300, 5e-324, -1e-300, 1e-12, 1e6, -1e6, 1e308, -1e308,
           2**31, 2**53 + 1, 2**63, -2**63, 10**30, 10**400, -10**400, float("nan"), float("inf"), float("-inf")]


def _weird_values(rng: random.Random):
    return rng.choice([
        None, True, False, "", "0.5", "NaN", "\u0000", "x" * 1000, {}, [], [[]], [[[]]], [None], [[0, 0]],
        [[0, 0], [1]], [[0, 0, 0]], [[0, "1"]], [[True, False]], [[1, 2], [3, 4], [5, 6]],
        {"center": [0, 0]}, [0] * 3, [[[[[[1]]]]]], {"a": {"b": {"c": []}}}, [float("nan"), 1],
        rng.choice(NUMBERS),
    ])


def _containers(node, path=()):
    """Every (path, container) in a parsed JSON tree."""
    out = []
    if isinstance(node, (dict, list)):
        out.append((path, node))
        items = node.items() if isinstance(node, dict) else enumerate(node)
        for k, v in items:
            out.extend(_containers(v, path + (k,)))
    return out


def mutate_tree(doc, rng: random.Random) -> tuple:
    """One structural mutation of a copy of ``doc``; returns (new doc, description)."""
    doc = copy.deepcopy(doc)
    path, node = rng.choice(_containers(doc))
    where = "/".join(map(str, path)) or "<root>"
    if isinstance(node, dict):
        if not node:
            node[rng.choice(KEY_NAMES)] = _weird_values(rng)
            return doc, f"add key at {where}"
        key = rng.choice(list(node))
        op = rng.choice(["delete", "rename", "retype", "number", "weird", "wrap", "add"])
        if op == "delete":
            del node[key]
        elif op == "rename":
            node[rng.choice(KEY_NAMES)] = node.pop(key)
        elif op == "retype":
            v = node[key]
            node[key] = json.dumps(v) if not isinstance(v, str) else [v]
        elif op == "number":
            node[key] = rng.choice(NUMBERS)
        elif op == "weird":
            node[key] = _weird_values(rng)
        elif op == "wrap":
            node[key] = [node[key]]
        else:
            node[rng.choice(KEY_NAMES)] = _weird_values(rng)
        return doc, f"{op} {where}/{key}"
    # a list
    if not node:
        node.append(_weird_values(rng))
        return doc, f"append to empty {where}"
    i = rng.randrange(len(node))
    op = rng.choice(["drop", "repeat", "swap", "number", "weird", "negate", "scale", "truncate", "extend"])
    if op == "drop":
        del node[i]
    elif op == "repeat":
        node.insert(i, copy.deepcopy(node[i]))
    elif op == "swap":
        j = rng.randrange(len(node))
        node[i], node[j] = node[j], node[i]
    elif op == "number":
        node[i] = rng.choice(NUMBERS)
    elif op == "weird":
        node[i] = _weird_values(rng)
    elif op == "negate" and isinstance(node[i], (int, float)) and not isinstance(node[i], bool):
        node[i] = -node[i]
    elif op == "scale" and isinstance(node[i], (int, float)) and not isinstance(node[i], bool):
        factor = rng.choice([1e-300, 1e-9, 1e9, 1e300, 10**400])
        v = node[i]
        node[i] = v * factor if isinstance(factor, float) or isinstance(v, int) else int(v) * factor
    elif op == "truncate":
        del node[i:]
    else:
        node.extend(copy.deepcopy(node[: rng.randrange(1, len(node) + 1)]))
    return doc, f"{op} {where}[{i}]"


def mutate_text(text: str, rng: random.Random) -> tuple:
    """One textual mutation; returns (bytes, description)."""
    data = text.encode("utf-8")
    op = rng.choice(["truncate", "bytes", "flip", "duplicate_key", "deep", "bom", "empty", "literal"])
    if op == "truncate":
        return data[: rng.randrange(len(data))], "truncate"
    if op == "bytes":
        pos = rng.randrange(len(data) + 1)
        junk = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 8)))
        return data[:pos] + junk + data[pos:], f"insert bytes {junk!r}"
    if op == "flip":
        pos = rng.randrange(len(data))
        return data[:pos] + bytes([data[pos] ^ (1 << rng.randrange(8))]) + data[pos + 1:], "flip a bit"
    if op == "duplicate_key":
        # repeat the first key with a weird value: JSON parsers keep the last one
        k = text.index('"')
        return (text[: k] + f'"friction": {json.dumps(_weird_values(rng))}, "contacts": 3, ' + text[k:]).encode(), \
            "duplicate keys"
    if op == "deep":
        depth = rng.choice([100, 5000, 100_000])
        return ("[" * depth + "]" * depth).encode(), f"nesting depth {depth}"
    if op == "bom":
        return b"\xef\xbb\xbf" + data, "utf-8 BOM"
    if op == "empty":
        return rng.choice([b"", b" ", b"null", b"[]", b"0", b'"x"', b"\xff\xfe"]), "degenerate document"
    # replace a number by a JSON-invalid literal
    lit = rng.choice(["NaN", "Infinity", "-Infinity", "1e999", "-1e999", "0x10", "01", "1.", ".5", "+1", "1" * 400])
    import re

    nums = list(re.finditer(r"-?\d+(\.\d+)?([eE][-+]?\d+)?", text))
    if not nums:
        return data, "no numbers"
    m = rng.choice(nums)
    return (text[: m.start()] + lit + text[m.end():]).encode(), f"literal {lit[:12]}"


def mutations(seeds: list, n: int, seed: int):
    """``n`` damaged documents (bytes, description) drawn reproducibly from ``seeds``."""
    rng = random.Random(seed)
    for case in range(n):
        doc = rng.choice(seeds)
        desc = []
        for _ in range(rng.choice([1, 1, 2, 3])):
            doc, d = mutate_tree(doc, rng)
            desc.append(d)
        text = json.dumps(doc, indent=rng.choice([None, 1]))
        if rng.random() < 0.25:
            data, d = mutate_text(text, rng)
            desc.append(d)
        else:
            data = text.encode("utf-8")
        yield case, data, "; ".join(desc)


# --------------------------------------------------------------------------- oracles


def check_object(obj) -> None:
    assert isinstance(obj, ArticulatedObject)
    n = obj.n_links
    assert n >= 1 and (obj.joints is None or (obj.joints.shape == (n + 1, 2) and np.all(np.isfinite(obj.joints))))
    assert obj.anchors.shape == (n, 2) and np.all(np.isfinite(obj.anchors)) and np.all(np.isfinite(obj.origin))
    assert np.isfinite(obj.friction) and obj.friction >= 0
    assert 3 <= obj.dim <= n + 2
    for i, L in enumerate(obj.links):
        assert L.points.ndim == 2 and L.points.shape[1] == 2 and L.size >= 3, f"link {i}: shape {L.points.shape}"
        assert L.normals.shape == L.points.shape
        assert np.all(np.isfinite(L.points)), f"link {i}: non-finite points"
        assert np.all(np.isfinite(L.normals)), f"link {i}: non-finite normals"
        assert np.allclose(np.linalg.norm(L.normals, axis=1), 1.0, atol=1e-6), f"link {i}: normals not unit"


def check_grasp(g) -> None:
    assert isinstance(g, Grasp)
    for c in g.contacts:
        # a link index, or a link name (resolved against the object: a URDF's or a named 3D link's)
        assert (isinstance(c.link, int) and not isinstance(c.link, bool)) or (isinstance(c.link, str) and c.link)
        if c.index is not None:
            assert isinstance(c.index, int) and not isinstance(c.index, bool)
        else:
            assert len(c.point) in (2, 3) and all(isinstance(x, float) and np.isfinite(x) for x in c.point)


def run_loader(loader, oracle, path: Path):
    """None when the outcome is acceptable, else a short description of what went wrong."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # a silent overflow is a wrong answer
        try:
            result = loader(path)
        except IcrError:
            return None
        except BaseException as exc:  # noqa: BLE001 - anything else is the finding
            return f"{type(exc).__name__}: {str(exc)[:120]}"
        try:
            oracle(result)
        except AssertionError as exc:
            return f"loaded an unusable result: {exc}"
        except IcrError:
            return None
        except BaseException as exc:  # noqa: BLE001
            return f"loaded, then analysing it raised {type(exc).__name__}: {str(exc)[:100]}"
    return None


def check_object_usable(obj) -> None:
    """A loaded object is valid and can be analysed (an IcrError from the analysis is fine)."""
    check_object(obj)
    grasp = [(l, j) for l in range(obj.n_links) for j in (0, obj.links[l].size // 3, 2 * obj.links[l].size // 3)]
    res = analyze_grasp(obj, grasp)
    assert np.isfinite(res.quality) and res.quality >= 0


def _fuzz(tmp_path, seeds, n, seed, loader, oracle):
    failures = {}
    path = tmp_path / "fuzzed.json"
    count = 0
    for case, data, desc in mutations(seeds, n, seed):
        path.write_bytes(data)
        problem = run_loader(loader, oracle, path)
        count += 1
        if problem is not None:
            kind = problem.split(":")[0] + ":" + problem.split(":")[1][:40] if ":" in problem else problem
            failures.setdefault(kind, (case, desc, problem))
    assert count == n
    report = "\n".join(f"  case {c}: [{d}] -> {p}" for c, d, p in failures.values())
    assert not failures, f"{len(failures)} kinds of failure in {n} mutations:\n{report}"


def test_fuzzed_object_files_give_icr_errors_or_valid_objects(tmp_path):
    _fuzz(tmp_path, object_seeds(), N_OBJECT_MUTATIONS, 20240601, load_object, check_object_usable)


def test_fuzzed_grasp_files_give_icr_errors_or_valid_grasps(tmp_path):
    _fuzz(tmp_path, grasp_seeds(), N_GRASP_MUTATIONS, 20240602, load_grasp, check_grasp)


def test_unmutated_seeds_load(tmp_path):
    """The fuzzer starts from files that are valid (otherwise it tests nothing)."""
    for i, doc in enumerate(object_seeds()):
        p = tmp_path / f"o{i}.json"
        p.write_text(json.dumps(doc))
        check_object(load_object(p))
    for i, doc in enumerate(grasp_seeds()):
        p = tmp_path / f"g{i}.json"
        p.write_text(json.dumps(doc))
        check_grasp(load_grasp(p))


def test_unreadable_paths_are_input_errors(tmp_path):
    (tmp_path / "dir.json").mkdir()
    for p in (tmp_path / "missing.json", tmp_path / "dir.json", tmp_path / "no" / "such" / "dir" / "x.json"):
        with pytest.raises(IcrError):
            load_object(p)
        with pytest.raises(IcrError):
            load_grasp(p)
    with pytest.raises(IcrError):
        load_object("not_a_builtin_example")


# --------------------------------------------------------------------------- what the fuzzer found, one by one


def _box_doc() -> dict:
    return json.loads((EXAMPLES / "rigid_box.json").read_text())


def _ellipse_doc() -> dict:
    return json.loads((EXAMPLES / "rigid_ellipse.json").read_text())


def _set(doc: dict, path: tuple, value) -> dict:
    node = doc
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    return doc


OBJECT_DAMAGE = {
    # name: (document builder, path, value)
    "ragged_joints": (_box_doc, ("joints",), [[0, 0], [1, 2, 3]]),
    "joints_mixed_depth": (_box_doc, ("joints",), [[0, 0], 1]),
    "int_beyond_float_in_friction": (_box_doc, ("friction",), 10**400),
    "int_beyond_float_in_joints": (_box_doc, ("joints",), [[0, 0], [10**400, 0]]),
    "int_beyond_float_in_polygon": (_box_doc, ("links", 0, "polygon", 0), [10**400, 0]),
    "int_beyond_float_in_spacing": (_box_doc, ("links", 0, "spacing"), 10**400),
    "int_beyond_float_in_axes": (_ellipse_doc, ("links", 0, "ellipse", "axes"), [10**400, 1]),
    "subnormal_spacing": (_box_doc, ("links", 0, "spacing"), 5e-324),
    "tiny_spacing": (_box_doc, ("links", 0, "spacing"), 1e-300),
    "polygon_vertex_near_float_max": (_box_doc, ("links", 0, "polygon", 0), [1e308, 1e308]),
    "polygon_vertex_far_out": (_box_doc, ("links", 0, "polygon", 0), [-1.7e308, 0]),
    "ellipse_axes_tiny": (_ellipse_doc, ("links", 0, "ellipse", "axes"), [1.5, 1e-300]),
    "ellipse_axes_near_float_max": (_ellipse_doc, ("links", 0, "ellipse", "axes"), [1e308, 1e308]),
    "ellipse_center_near_float_max": (_ellipse_doc, ("links", 0, "ellipse", "center"), [1.7e308, 1.7e308]),
    "ellipse_center_far_out": (_ellipse_doc, ("links", 0, "ellipse", "center"), [0.0, 1e308]),
    "joint_far_out": (_box_doc, ("joints",), [[0, 0], [1e308, 0]]),
}


@pytest.mark.parametrize("name", sorted(OBJECT_DAMAGE))
def test_damaged_object_is_an_input_error_or_a_valid_object(name, tmp_path):
    build, path, value = OBJECT_DAMAGE[name]
    doc = _set(build(), path, value)
    p = tmp_path / f"{name}.json"
    p.write_text(json.dumps(doc))
    problem = run_loader(load_object, check_object_usable, p)
    assert problem is None, problem
    # the dict entry point must behave the same way
    problem = run_loader(lambda _: object_from_dict(doc, "<dict>"), check_object_usable, p)
    assert problem is None, problem


GRASP_DAMAGE = {
    "point_of_lists": {"contacts": [{"link": 0, "point": [[1], [2]]}]},
    "point_of_empty_lists": {"contacts": [{"link": 0, "point": [[], []]}]},
    "point_int_beyond_float": {"contacts": [{"link": 0, "point": [10**400, 0]}]},
    "result_with_non_dict_grasp_contacts": {"grasp": {"contacts": [3, None]}},
}


@pytest.mark.parametrize("name", sorted(GRASP_DAMAGE))
def test_damaged_grasp_is_an_input_error_or_a_valid_grasp(name, tmp_path):
    doc = GRASP_DAMAGE[name]
    p = tmp_path / f"{name}.json"
    p.write_text(json.dumps(doc))
    problem = run_loader(load_grasp, check_grasp, p)
    assert problem is None, problem
    if "contacts" in doc:
        problem = run_loader(lambda _: grasp_from_dict(doc, "<dict>"), check_grasp, p)
        assert problem is None, problem


# --------------------------------------------------------------------------- result files read by `icr-opt verify`


_RESULT_CACHE: dict = {}


def _result_doc(tmp_path) -> dict:
    """A fresh copy of a valid ``solve --out`` result for rigid_box (solved once per session)."""
    from icr_opt.cli import main

    if "doc" not in _RESULT_CACHE:
        out = tmp_path / "seed_result.json"
        assert main(["solve", "rigid_box", "--quiet", "--out", str(out)]) == 0
        _RESULT_CACHE["doc"] = json.loads(out.read_text())
    return copy.deepcopy(_RESULT_CACHE["doc"])


RESULT_DAMAGE = {
    "fraction_text": ("fraction", "half"),
    "fraction_list": ("fraction", [0.5]),
    "quality_int_beyond_float": ("quality", 10**400),
    "friction_int_beyond_float": ("friction", 10**400),
    "threshold_text": ("quality_threshold", "0.1"),
    "regions_not_a_list": ("regions", {"0": []}),
    "grasp_missing": ("grasp", None),
}


@pytest.mark.parametrize("name", sorted(RESULT_DAMAGE))
def test_verify_reports_a_damaged_result_file_as_an_error(name, tmp_path, capsys):
    from icr_opt.cli import main

    key, value = RESULT_DAMAGE[name]
    doc = _result_doc(tmp_path)
    doc[key] = value
    p = tmp_path / "damaged.json"
    p.write_text(json.dumps(doc))
    capsys.readouterr()
    try:
        code = main(["verify", "rigid_box", str(p), "--samples", "5"])
    except BaseException as exc:  # noqa: BLE001
        pytest.fail(f"verify crashed with {type(exc).__name__}: {exc}")
    assert code == 2, capsys.readouterr()


def test_verify_reports_a_truncated_result_file_as_an_error(tmp_path, capsys):
    from icr_opt.cli import main

    text = json.dumps(_result_doc(tmp_path))
    p = tmp_path / "truncated.json"
    for cut in (1, len(text) // 3, len(text) // 2, len(text) - 1):
        p.write_text(text[:cut])
        assert main(["verify", "rigid_box", str(p), "--samples", "5"]) == 2


def test_fuzzed_result_files_give_icr_errors_or_results(tmp_path):
    from icr_opt.icr import IcrResult
    from icr_opt.results_check import icr_result_from_dict

    doc = _result_doc(tmp_path)
    obj = load_object("rigid_box")
    rng = random.Random(20240603)
    failures = {}
    for case in range(300):
        d = copy.deepcopy(doc)
        key = rng.choice(sorted(d))
        op = rng.choice(["delete", "number", "weird", "deep"])
        if op == "delete":
            del d[key]
        elif op == "number":
            d[key] = rng.choice(NUMBERS)
        elif op == "weird":
            d[key] = _weird_values(rng)
        else:
            d, _ = mutate_tree(d, rng)
        d = json.loads(json.dumps(d))  # what a reader would see (NaN round-trips as a float)
        try:
            res = icr_result_from_dict(d, obj, "r.json")
        except IcrError:
            continue
        except BaseException as exc:  # noqa: BLE001
            failures.setdefault(f"{type(exc).__name__}: {str(exc)[:60]}", (case, op, key))
            continue
        assert isinstance(res, IcrResult)
    assert not failures, "\n".join(f"{k}  (case {c}: {op} {key})" for k, (c, op, key) in failures.items())
