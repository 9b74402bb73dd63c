"""Reading objects, grasps and results from JSON; writing files atomically.

Object file::

    {"name": "...", "friction": 0.5, "joints": [[x, y], ...],
     "links": [ {"points": [[x, y], ...], "normals": [[nx, ny], ...]}
              | {"polygon": [[x, y], ...], "spacing": s}
              | {"ellipse": {"center": [x, y], "axes": [a, b], "angle": rad}, "samples": m} ]}

``joints`` ``[Q_0, …, Q_n]`` describes a serial revolute chain.  Instead,
every link but link 0 may carry its own joint (trees, prismatic joints), and
``loops`` may close kinematic loops (docs/kinematics.md)::

    {"friction": 0.5, "origin": [x, y],
     "links": [{...}, {..., "joint": {"type": "revolute", "parent": 0, "at": [x, y]}},
               {..., "joint": {"type": "prismatic", "parent": 0, "axis": [ax, ay]}}],
     "loops": [{"links": [a, b], "at": [x, y]}]}

``origin`` (the root's rotation reference) defaults to link 0's area
centroid; a prismatic joint may give ``at`` (where its axis is drawn).
Neither ``joints`` nor per-link joints: a rigid object (one link).
``friction`` ≥ 0 (0: frictionless).  ``description`` (text) and
``default_contacts`` (contacts per link for the grasp search, e.g.
``[2, 1, 0, 2]``) are optional.

Grasp file::

    {"contacts": [{"link": 0, "index": 17}, {"link": 1, "point": [x, y]}, ...]}

Every problem is an :class:`~icr_opt.errors.InputError` naming the file and
the field.
"""

from __future__ import annotations

import json
import math
import os
import secrets
from contextlib import ExitStack, contextmanager
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError
from .grasp import Contact, Grasp
from .model import (
    MAX_MAGNITUDE,
    ArticulatedObject,
    LoopJoint,
    area_centroid,
    link_from_ellipse,
    link_from_points,
    link_from_polygon,
    serial_object,
)

__all__ = [
    "builtin_examples",
    "all_examples",
    "load_object",
    "object_from_dict",
    "load_grasp",
    "grasp_from_dict",
    "result_grasp_rows",
    "read_json",
    "read_user_file",
    "parse_json",
    "write_atomic",
    "write_text",
    "atomic_path",
    "atomic_paths",
    "check_output_path",
    "check_output_paths",
    "dumps",
    "MAX_JSON_BYTES",
    "builtin_example_text",
    "grasp_to_dict",
    "object_reference",
    "check_object_reference",
    "region_to_dict",
    "region_from_dict",
    "regions_from_dict",
    "icr_result_to_dict",
    "icr_result_from_dict",
    "search_to_dict",
    "search_from_dict",
    "solution_to_dict",
    "solution_from_dict",
    "certificate_to_dict",
    "analysis_to_dict",
    "analysis_from_dict",
    "verify_to_dict",
    "verify_from_dict",
    "regions_csv",
    "write_outputs",
]

#: Largest JSON file read (bytes): a larger one is refused before it is parsed.
MAX_JSON_BYTES = 64 * 1024 * 1024

_OBJECT_KEYS = {"name", "description", "friction", "joints", "links", "default_contacts", "origin", "loops"}
_OBJECT_REQUIRED = {"friction", "links"}
_LINK_KINDS = {
    "points": ({"points", "normals", "joint"}, {"points", "normals"}),
    "polygon": ({"polygon", "spacing", "joint"}, {"polygon", "spacing"}),
    "ellipse": ({"ellipse", "samples", "joint"}, {"ellipse"}),
}
_JOINT_KEYS = {"revolute": ({"type", "parent", "at"}, {"type", "parent", "at"}),
               "prismatic": ({"type", "parent", "axis", "at"}, {"type", "parent", "axis"})}
_ELLIPSE_KEYS = {"center", "axes", "angle"}


class _DuplicateKey(ValueError):
    pass


def _no_duplicate_keys(pairs: list) -> dict:
    out: dict = {}
    for key, value in pairs:
        if key in out:
            raise _DuplicateKey(key)
        out[key] = value
    return out


def parse_json(text: str) -> Any:
    """``json.loads`` that refuses duplicate keys (raises ``ValueError`` naming the key)."""
    return json.loads(text, object_pairs_hook=_no_duplicate_keys)


def read_user_file(path: str | os.PathLike, kind: str = "JSON file", max_bytes: int | None = None) -> str:
    """The UTF-8 text of a file the user gave; every failure is an InputError naming the file and why.

    Parameters
    ----------
    path
        The file.
    kind
        What the file should be, for the messages (``"JSON file"``, ``"JSON-lines file"``).
    max_bytes
        Larger files are refused before they are read (None: no limit; :func:`read_json` uses
        :data:`MAX_JSON_BYTES`).

    Returns
    -------
    str
    """
    src = str(path)
    try:
        with open(path, "rb") as fh:
            if max_bytes is None:
                raw = fh.read()
            else:
                size = os.fstat(fh.fileno()).st_size
                if size > max_bytes:
                    raise InputError(f"file of {size} bytes is above the limit of {max_bytes} bytes", src)
                raw = fh.read(max_bytes + 1)  # also bounds what a pipe or device can feed
                if len(raw) > max_bytes:
                    raise InputError(f"more than {max_bytes} bytes, the limit for a {kind}", src)
        return raw.decode("utf-8")
    except FileNotFoundError:
        raise InputError("no such file", src) from None
    except IsADirectoryError:
        raise InputError(f"is a directory, not a {kind}", src) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read: {exc}", src) from None


def read_json(path: str | os.PathLike) -> Any:
    """Parse a JSON file; errors name the file (and line/column of a syntax error).

    Files above :data:`MAX_JSON_BYTES` and objects with a duplicate key (where
    ``json`` would silently keep the last value) are refused.
    """
    src = str(path)
    text = read_user_file(path, "JSON file", MAX_JSON_BYTES)
    try:
        # NaN/Infinity literals parse to floats here; the field checks reject them by name.
        return parse_json(text)
    except _DuplicateKey as exc:
        raise InputError(f"duplicate key {exc.args[0]!r} in one JSON object", src) from None
    except json.JSONDecodeError as exc:
        raise InputError(f"malformed JSON: {exc.msg} at line {exc.lineno} column {exc.colno}", src) from None
    except (ValueError, RecursionError) as exc:
        raise InputError(f"malformed JSON: {exc}", src) from None


def _check_keys(d: Any, allowed: set, required: set, src: str | None, where: str) -> None:
    if not isinstance(d, dict):
        raise InputError(f"must be a JSON object, got {type(d).__name__}", src, where or None)
    missing = sorted(required - d.keys())
    if missing:
        raise InputError(f"missing field {missing[0]!r}", src, where or None)
    extra = sorted(set(d.keys()) - allowed)
    if extra:
        raise InputError(f"unknown field {extra[0]!r} (allowed: {', '.join(sorted(allowed))})", src, where or None)


def _scalar(v: Any, src: str | None, where: str, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise InputError(f"{what} must be a number, got {json.dumps(v)[:40]}", src, where)
    try:
        x = float(v)
    except OverflowError:
        raise InputError(f"{what} is too large", src, where) from None
    if not math.isfinite(x):
        raise InputError(f"{what} must be finite", src, where)
    if abs(x) > MAX_MAGNITUDE:
        raise InputError(f"{what} must be at most {MAX_MAGNITUDE:g} in magnitude, got {x:g}", src, where)
    return x


def _pair(v: Any, src: str | None, where: str, what: str) -> list:
    if not isinstance(v, list) or len(v) != 2:
        raise InputError(f"{what} must be a pair [x, y], got {json.dumps(v)[:40]}", src, where)
    return [_scalar(x, src, f"{where}[{i}]", what) for i, x in enumerate(v)]


def _pairs(v: Any, src: str | None, where: str, what: str) -> np.ndarray:
    """A list of [x, y] pairs as an (N, 2) array; every element checked."""
    if not isinstance(v, list) or not v:
        raise InputError(f"{what} must be a non-empty list of [x, y] pairs", src, where)
    return np.array([_pair(p, src, f"{where}[{i}]", what) for i, p in enumerate(v)], dtype=float).reshape(-1, 2)


def _relabel(exc: InputError, src: str | None) -> InputError:
    return InputError(exc.reason, src, exc.field)


def object_from_dict(data: Any, source: str | None = None, default_name: str = "", base_dir: str | None = None):
    """Build an :class:`ArticulatedObject` from the parsed object JSON.

    ``"dim": 3`` data gives a 3D object (:func:`icr_opt.three_d.io.object3d_from_dict`;
    mesh paths are relative to ``base_dir``).
    """
    if isinstance(data, dict) and "dim" in data:
        from .three_d.io import is_3d_data, object3d_from_dict

        if is_3d_data(data):
            return object3d_from_dict(data, source, default_name, base_dir)
        if data["dim"] != 2 or isinstance(data["dim"], bool):
            raise InputError(f"dim must be 2 or 3, got {json.dumps(data['dim'])[:40]}", source, "dim")
        data = {k: v for k, v in data.items() if k != "dim"}
    _check_keys(data, _OBJECT_KEYS, _OBJECT_REQUIRED, source, "")
    name = data.get("name", default_name)
    if not isinstance(name, str):
        raise InputError("name must be a string", source, "name")
    mu = _scalar(data["friction"], source, "friction", "friction")
    if mu < 0:
        raise InputError(f"friction must be ≥ 0 (0: frictionless), got {mu:g}", source, "friction")
    links_data = data["links"]
    if not isinstance(links_data, list) or not links_data:
        raise InputError("links must be a non-empty list", source, "links")
    per_link = [i for i, ld in enumerate(links_data) if isinstance(ld, dict) and "joint" in ld]
    j = None
    if "joints" in data:
        if per_link:
            raise InputError(f"give either the joints list or a joint per link, not both (links[{per_link[0]}] has a"
                             " joint)", source, "joints")
        if "origin" in data or "loops" in data:
            raise InputError(f"a joints list fixes the origin (joints[0]) and has no loops; drop"
                             f" {'origin' if 'origin' in data else 'loops'} or describe the joints per link",
                             source, "origin" if "origin" in data else "loops")
        j = _pairs(data["joints"], source, "joints", "joints")
        if j.shape[0] != len(links_data) + 1:
            raise InputError(f"{len(links_data)} links need {len(links_data) + 1} joints (base, joints, free end),"
                             f" got {j.shape[0]}", source, "joints")
    links = []
    for i, ld in enumerate(links_data):
        where = f"links[{i}]"
        if not isinstance(ld, dict):
            raise InputError("must be a JSON object", source, where)
        kinds = [k for k in _LINK_KINDS if k in ld]
        if len(kinds) != 1:
            raise InputError("give exactly one of 'points' (with 'normals'), 'polygon' (with 'spacing'), 'ellipse'",
                             source, where)
        allowed, required = _LINK_KINDS[kinds[0]]
        _check_keys(ld, allowed, required, source, where)
        try:
            if kinds[0] == "points":
                pts = _pairs(ld["points"], source, f"{where}.points", "points")
                nrm = _pairs(ld["normals"], source, f"{where}.normals", "normals")
                links.append(link_from_points(pts, nrm, where))
            elif kinds[0] == "polygon":
                verts = _pairs(ld["polygon"], source, f"{where}.polygon", "polygon vertices")
                spacing = _scalar(ld["spacing"], source, f"{where}.spacing", "spacing")
                links.append(link_from_polygon(verts, spacing, where))
            else:
                e = ld["ellipse"]
                _check_keys(e, _ELLIPSE_KEYS, {"center", "axes"}, source, f"{where}.ellipse")
                center = _pair(e["center"], source, f"{where}.ellipse.center", "center")
                axes = _pair(e["axes"], source, f"{where}.ellipse.axes", "axes")
                angle = _scalar(e.get("angle", 0.0), source, f"{where}.ellipse.angle", "angle")
                samples = ld.get("samples", 100)
                if isinstance(samples, bool) or not isinstance(samples, int):
                    raise InputError("samples must be an integer", source, f"{where}.samples")
                if samples > 10_000_000:
                    raise InputError(f"samples {samples} is above the limit 10^7", source, f"{where}.samples")
                links.append(link_from_ellipse(center, axes, angle, samples, where))
        except InputError as exc:
            raise _relabel(exc, source) from None
    dc = data.get("default_contacts")
    if dc is not None and not (isinstance(dc, list) and all(isinstance(c, int) and not isinstance(c, bool) for c in dc)):
        raise InputError("default_contacts must be a list of integers", source, "default_contacts")
    try:
        if j is not None:
            return serial_object(links, j, mu, name, dc)
        return _tree_from_dict(data, links, mu, name, dc, source)
    except InputError as exc:
        raise _relabel(exc, source) from None


def _tree_from_dict(data: dict, links: list, mu: float, name: str, dc, source: str | None) -> ArticulatedObject:
    """An object described joint by joint (``links[i].joint``, ``origin``, ``loops``)."""
    n = len(links)
    parents, types = [-1], ["root"]
    anchors, axes = np.zeros((n, 2)), np.zeros((n, 2))
    for i, ld in enumerate(data["links"]):
        where = f"links[{i}].joint"
        if i == 0:
            if "joint" in ld:
                raise InputError("link 0 is the root and has no joint; its pose is the object's", source, where)
            continue
        if "joint" not in ld:
            raise InputError("missing field 'joint' (every link but link 0 hangs from a parent; or give a joints list"
                             " for a serial chain)", source, f"links[{i}]")
        jd = ld["joint"]
        if not isinstance(jd, dict):
            raise InputError(f"must be a JSON object, got {type(jd).__name__}", source, where)
        kind = jd.get("type")
        if not isinstance(kind, str) or kind not in _JOINT_KEYS:
            raise InputError(f"joint type must be 'revolute' or 'prismatic', got {json.dumps(kind)[:40]}", source,
                             f"{where}.type")
        _check_keys(jd, *_JOINT_KEYS[kind], source, where)
        parent = jd["parent"]
        if isinstance(parent, bool) or not isinstance(parent, int) or not 0 <= parent < i:
            raise InputError(f"parent must be an earlier link (0..{i - 1}), got {json.dumps(parent)[:40]}", source,
                             f"{where}.parent")
        parents.append(parent)
        types.append(kind)
        if "at" in jd:
            anchors[i] = _pair(jd["at"], source, f"{where}.at", "at")
        else:
            anchors[i] = area_centroid(links[i].points)
        if kind == "prismatic":
            axis = np.array(_pair(jd["axis"], source, f"{where}.axis", "axis"))
            if not np.max(np.abs(axis)) > 0:
                raise InputError("axis must be a non-zero direction [x, y]", source, f"{where}.axis")
            axes[i] = axis
    if "origin" in data:
        origin = _pair(data["origin"], source, "origin", "origin")
    else:
        origin = area_centroid(links[0].points)
    loops_data = data.get("loops", [])
    if not isinstance(loops_data, list):
        raise InputError("loops must be a list of {\"links\": [a, b], \"at\": [x, y]}", source, "loops")
    loops = []
    for i, lp in enumerate(loops_data):
        where = f"loops[{i}]"
        _check_keys(lp, {"links", "at"}, {"links", "at"}, source, where)
        pair = lp["links"]
        if (not isinstance(pair, list) or len(pair) != 2
                or any(isinstance(v, bool) or not isinstance(v, int) for v in pair)):
            raise InputError(f"links must be a pair of link numbers [a, b], got {json.dumps(pair)[:40]}", source,
                             f"{where}.links")
        bad = [v for v in pair if not 0 <= v < n]
        if bad:
            raise InputError(f"link {bad[0]} does not exist (the object has links 0..{n - 1})", source, f"{where}.links")
        if pair[0] == pair[1]:
            raise InputError(f"a loop joint links two different links, got link {pair[0]} twice", source,
                             f"{where}.links")
        loops.append(LoopJoint(pair[0], pair[1], tuple(_pair(lp["at"], source, f"{where}.at", "at"))))
    if n == 1 and not loops:  # a rigid object: the one-link chain about its origin
        return serial_object(links, [origin, origin], mu, name, dc)
    return ArticulatedObject(tuple(links), None, mu, np.array(parents), anchors, name, dc, tuple(types), axes,
                             origin, tuple(loops))


def builtin_examples() -> dict[str, str]:
    """Built-in 2D example objects: name -> one-line description (:func:`all_examples` adds the 3D ones)."""
    out = {}
    for entry in sorted(resources.files("icr_opt.examples").iterdir(), key=lambda p: p.name):
        if entry.name.endswith(".json"):
            data = json.loads(entry.read_text(encoding="utf-8"))
            out[entry.name[:-5]] = data.get("description", "")
    return out


def all_examples() -> dict[str, str]:
    """Every built-in example, the 2D ones then the 3D ones: name -> one-line description."""
    from .three_d.examples import EXAMPLES_3D

    return {**builtin_examples(), **{name: d.get("description", "") for name, d in EXAMPLES_3D.items()}}


def _builtin_text(name: str) -> str | None:
    entry = resources.files("icr_opt.examples").joinpath(f"{name}.json")
    return entry.read_text(encoding="utf-8") if entry.is_file() else None


def builtin_example_text(name: str) -> str:
    """The object JSON of the built-in example ``name``, 2D or 3D (``icr-opt examples NAME`` prints it).

    Returns
    -------
    str
        The file's text, ready to save and edit.
    """
    from .three_d.examples import EXAMPLES_3D

    if name in EXAMPLES_3D:
        return dumps(EXAMPLES_3D[name])
    text = _builtin_text(name) if name in builtin_examples() else None
    if text is None:
        raise InputError(f"no built-in example of that name (built-ins: {', '.join(all_examples())})", name)
    return text if text.endswith("\n") else text + "\n"


def load_object(path_or_name: str | os.PathLike) -> ArticulatedObject:
    """Load an object from a JSON file, or a built-in example by name (see ``icr-opt examples``)."""
    p = Path(path_or_name)
    try:
        is_file = p.exists()
    except (OSError, ValueError):  # e.g. a name too long for the file system, or a NUL byte
        is_file = False
    if is_file or p.suffix == ".json" or os.sep in str(path_or_name):
        data = read_json(p)
        return object_from_dict(data, str(p), p.stem, str(p.parent))
    name = str(path_or_name)
    text = _builtin_text(name) if name in builtin_examples() else None
    if text is None:
        from .three_d.examples import EXAMPLES_3D, load_example_3d

        if name in EXAMPLES_3D:
            return load_example_3d(name)
        known = ", ".join(all_examples())
        raise InputError(f"no such file, and no built-in example of that name (built-ins: {known})", name)
    return object_from_dict(parse_json(text), f"<built-in {name}>", name)


#: Fields icr_opt itself adds to a written contact (:func:`grasp_to_dict` with the object); a grasp
#: file may carry them, and a contact that has them is read by its ``index``.
_WRITTEN_CONTACT_FIELDS = frozenset({"normal", "requested_point", "snap_distance"})


def grasp_to_dict(grasp: Grasp, obj: ArticulatedObject | None = None) -> dict:
    """JSON form of a grasp (:meth:`Grasp.to_dict`; :func:`grasp_from_dict` reads it back).

    Each contact is ``{"link", "index"}``; with ``obj`` it also carries the
    sample's ``point`` and ``normal``.  A contact that was asked for by
    ``point`` and snapped keeps it as ``requested_point`` with its
    ``snap_distance``; an unresolved one is ``{"link", "point"}``.
    """
    rows = []
    for c in grasp.contacts:
        row: dict = {"link": int(c.link)}
        if c.index is not None:
            row["index"] = int(c.index)
        if obj is not None and c.index is not None:
            L = obj.links[c.link]
            row["point"] = L.points[c.index].tolist()
            row["normal"] = L.normals[c.index].tolist()
        elif c.point is not None:
            row["point"] = list(c.point)
        if c.point is not None and c.index is not None:
            row["requested_point"] = list(c.point)
            row["snap_distance"] = float(c.snap_distance)
        rows.append(row)
    return {"contacts": rows}


def _coordinates(p: Any, src: str | None, where: str, what: str) -> tuple:
    """A point of a 2D ([x, y]) or 3D ([x, y, z]) object."""
    if isinstance(p, list) and len(p) == 3:
        return tuple(_scalar(x, src, f"{where}[{i}]", what) for i, x in enumerate(p))
    return tuple(_pair(p, src, where, what))


def grasp_from_dict(data: Any, source: str | None = None) -> Grasp:
    """Build a :class:`Grasp` from parsed grasp JSON (points are resolved later).

    A contact gives ``index`` or ``point``.  A contact written by icr_opt
    (:func:`grasp_to_dict`: ``normal`` and possibly ``requested_point`` /
    ``snap_distance`` beside its ``index`` and ``point``) is read back by its
    ``index``; its requested point and snap distance are kept, so the
    ``grasp`` of any result is itself a valid grasp file and reads back equal.
    """
    _check_keys(data, {"contacts", "name", "description"}, {"contacts"}, source, "")
    rows = data["contacts"]
    if not isinstance(rows, list):
        raise InputError("contacts must be a list", source, "contacts")
    if not rows:
        raise InputError("contacts must not be empty", source, "contacts")
    contacts = []
    for i, row in enumerate(rows):
        where = f"contacts[{i}]"
        _check_keys(row, {"link", "index", "point"} | _WRITTEN_CONTACT_FIELDS, {"link"}, source, where)
        requested, snap = None, 0.0
        if "index" in row and _WRITTEN_CONTACT_FIELDS & row.keys():
            # a contact as written by icr_opt: its index is the contact, point and normal are derived from it
            if ("requested_point" in row) != ("snap_distance" in row):
                raise InputError("requested_point and snap_distance are written together; give both or neither",
                                 source, where)
            if "requested_point" in row:
                requested = _coordinates(row["requested_point"], source, f"{where}.requested_point", "requested_point")
                snap = _scalar(row["snap_distance"], source, f"{where}.snap_distance", "snap_distance")
                if snap < 0:
                    raise InputError(f"snap_distance must be ≥ 0, got {snap:g}", source, f"{where}.snap_distance")
            row = {k: row[k] for k in ("link", "index")}
        elif _WRITTEN_CONTACT_FIELDS & row.keys():
            extra = sorted(_WRITTEN_CONTACT_FIELDS & row.keys())[0]
            raise InputError(f"field {extra!r} is only read beside an 'index'", source, where)
        if ("index" in row) == ("point" in row):
            raise InputError("give exactly one of 'index' and 'point'", source, where)
        link = row["link"]
        if isinstance(link, bool) or not isinstance(link, int):
            raise InputError(f"link must be an integer, got {json.dumps(link)[:40]}", source, f"{where}.link")
        if "index" in row:
            idx = row["index"]
            if isinstance(idx, bool) or not isinstance(idx, int):
                raise InputError(f"index must be an integer, got {json.dumps(idx)[:40]}", source, f"{where}.index")
            contacts.append(Contact(link, idx, requested, snap))
        else:
            contacts.append(Contact(link, None, _coordinates(row["point"], source, f"{where}.point", "point")))
    return Grasp(contacts, source)


def result_grasp_rows(g: Any) -> Any:
    """The ``grasp`` of a result file reduced to a grasp file's fields (``link``, ``index``)."""
    if isinstance(g, dict) and isinstance(g.get("contacts"), list):
        return {"contacts": [{k: v for k, v in c.items() if k in ("link", "index")} if isinstance(c, dict) else c
                             for c in g["contacts"]]}
    return g


def load_grasp(path: str | os.PathLike) -> Grasp:
    """Load a grasp file; also accepts a result file of ``icr-opt solve`` or ``certify --json`` (its ``grasp``)."""
    data = read_json(path)
    if isinstance(data, dict) and "grasp" in data and "contacts" not in data:
        return grasp_from_dict(data["grasp"], f"{path} (grasp)")
    return grasp_from_dict(data, str(path))


# ---------------------------------------------------------------------------
# Results: one to_dict / from_dict pair per thing the command line writes.
# ``x_from_dict(x_to_dict(x, obj), obj)`` rebuilds ``x``; whatever can be
# recomputed from the object is recomputed and must agree with the file.
# ---------------------------------------------------------------------------


def _need(d: Any, key: str, src: str | None, where: str) -> Any:
    if not isinstance(d, dict) or key not in d:
        raise InputError(f"missing field {key!r}", src, where or None)
    return d[key]


_REQUIRED = object()


def is_finite_number(v: Any) -> bool:
    """Whether ``v`` is an int or float (not a bool) with a finite value; huge JSON integers give False."""
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        return False
    try:
        return math.isfinite(float(v))
    except OverflowError:
        return False


def _number(d: dict, key: str, src: str | None, where: str, low: float = 0.0, strict: bool = False,
            default: Any = _REQUIRED) -> Any:
    """``d[key]`` as a finite float ≥ ``low`` (> ``low`` when ``strict``).

    Without ``default`` the field is required; with it, an absent or null field gives ``default``.
    """
    if default is _REQUIRED:
        v = _need(d, key, src, where)
    else:
        v = d.get(key) if isinstance(d, dict) else None
        if v is None:
            return default
    field_name = f"{where}.{key}" if where else key
    ok = isinstance(v, (int, float)) and is_finite_number(v) and (float(v) > low if strict else float(v) >= low)
    if not ok:
        raise InputError(f"must be a finite number {'>' if strict else '≥'} {low:g}, got {json.dumps(v)[:40]}", src,
                         field_name)
    return float(v)


def _integer(v: Any, src: str | None, where: str, low: int = 0) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < low:
        raise InputError(f"must be an integer ≥ {low}, got {json.dumps(v)[:40]}", src, where)
    return v


def object_reference(obj: Any) -> str:
    """What a result records of its object (field ``object``): the object's name."""
    return str(getattr(obj, "name", "") or "")


def check_object_reference(data: Any, obj: Any, source: str | None = None) -> None:
    """InputError when ``data["object"]`` names another object than ``obj`` (an absent or empty name passes)."""
    name = data.get("object") if isinstance(data, dict) else None
    if name is not None and not isinstance(name, str):
        raise InputError(f"must be the object's name, got {json.dumps(name)[:40]}", source, "object")
    if name and obj.name and name != obj.name:
        raise InputError(f"the result is for object {name!r}, not {obj.name!r}", source, "object")


def _basis_to_dict(basis) -> dict:
    return {"kind": basis.kind, "torque_length": basis.torque_length}


def _basis_from_dict(data: dict, obj, source: str | None):
    from .wrench import WrenchBasis, as_basis

    d = data.get("basis", {}) or {}
    try:
        if getattr(obj, "space_dim", 2) == 3:
            return WrenchBasis(d.get("kind", "relative"), d.get("torque_length", 1.0))
        return as_basis(WrenchBasis(d.get("kind", "auto"), d.get("torque_length", 1.0)), obj)
    except (InputError, AttributeError, TypeError):
        raise InputError("basis must be {'kind': 'auto'|'absolute'|'relative', 'torque_length': L} and defined for"
                         " the object", source, "basis") from None


def region_to_dict(region) -> dict:
    """JSON form of a :class:`~icr_opt.icr.Region` (:meth:`Region.to_dict`).

    The sorted ``indices``, the run's ``start``/``stop``, ``size``,
    ``arc_length``, ``end_points`` (``[[x, y], …]``) and ``redundant``
    (``null`` when not checked).
    """
    return {"link": int(region.link), "contact_index": int(region.contact_index), "indices": region.indices.tolist(),
            "start": int(region.start), "stop": int(region.stop), "size": region.size,
            "arc_length": float(region.arc_length), "end_points": np.asarray(region.end_points).tolist(),
            "redundant": None if region.redundant is None else bool(region.redundant)}


def region_from_dict(rd: Any, obj: Any, link: int, index: int, source: str | None = None, where: str = "region"):
    """Rebuild the :class:`~icr_opt.icr.Region` of the contact ``(link, index)`` from its JSON.

    Shared by the 2D and the 3D result readers.  ``indices`` must be
    distinct integers in range and contain the contact (or be empty: rule
    ``paper`` when the contact itself does not qualify).  On a 2D object
    they must also be one run along the contour, and ``start``, ``stop``,
    ``arc_length`` and ``end_points`` are recomputed from it; on a 3D object
    (mesh vertices) ``start = stop = -1``.  ``redundant`` is read as written
    (true, false, or null / absent: not checked).

    Returns
    -------
    Region
    """
    from .icr import Region, cyclic_run, make_region

    got = _need(rd, "link", source, where)
    if got != link or isinstance(got, bool):
        raise InputError(f"link {got!r} differs from the contact's link {link}", source, f"{where}.link")
    ind = _need(rd, "indices", source, where)
    m = obj.links[link].size
    if not isinstance(ind, list) or any(isinstance(i, bool) or not isinstance(i, int) or not 0 <= i < m for i in ind):
        raise InputError(f"indices must be integers in 0..{m - 1}", source, f"{where}.indices")
    if len(set(ind)) != len(ind):
        seen: set = set()
        dup = next(i for i in ind if i in seen or seen.add(i))
        raise InputError(f"index {dup} is listed twice", source, f"{where}.indices")
    if ind and index not in set(ind):
        raise InputError(f"the region does not contain its contact (index {index})", source, f"{where}.indices")
    redundant = rd.get("redundant")
    if redundant is not None and not isinstance(redundant, bool):
        raise InputError(f"must be true, false or null, got {json.dumps(redundant)[:40]}", source,
                         f"{where}.redundant")
    if getattr(obj, "space_dim", 2) == 3:
        return Region(int(link), int(index), np.array(sorted(ind), dtype=int), -1, -1, m, redundant=redundant)
    mask = np.zeros(m, dtype=bool)
    mask[np.array(ind, dtype=int)] = True
    idx, first, last = cyclic_run(mask, index)
    if ind and idx.size != len(ind):
        raise InputError("indices are not one connected run along the contour", source, f"{where}.indices")
    return make_region(obj, link, index, idx, first, last, redundant)


def regions_from_dict(data: Any, obj: Any, grasp: Grasp, source: str | None = None) -> tuple:
    """The ``regions`` of a result: one :func:`region_from_dict` per contact of the resolved ``grasp``."""
    regions_data = _need(data, "regions", source, "")
    if not isinstance(regions_data, list) or len(regions_data) != len(grasp):
        raise InputError(f"regions must be a list with one entry per contact ({len(grasp)})", source, "regions")
    return tuple(region_from_dict(rd, obj, link, index, source, f"regions[{c}]")
                 for c, (rd, (link, index)) in enumerate(zip(regions_data, grasp.pairs())))


def icr_result_to_dict(result, obj: Any = None) -> dict:
    """JSON form of an :class:`~icr_opt.icr.IcrResult` (``icr-opt solve --out``; :func:`icr_result_from_dict`).

    With ``obj``, the grasp's contacts carry their points and normals and the
    result names its ``object``.
    """
    out = {
        "force_closure": True,
        "quality": float(result.quality),
        "quality_threshold": float(result.quality_threshold),
        "fraction": float(result.fraction),
        "rule": result.rule,
        "backend": result.backend,
        "basis": _basis_to_dict(result.basis),
        "friction": result.mu,
        "grasp": grasp_to_dict(result.grasp, obj),
        "regions": [region_to_dict(r) for r in result.regions],
        "n_zones": list(result.n_zones),
        "timings": dict(result.timings),
    }
    if result.min_quality is not None:
        out["min_quality"] = float(result.min_quality)
    if hasattr(result, "cone_edges"):  # a 3D result (IcrResult3D)
        out["space_dim"] = 3
        out["cone_edges"] = int(result.cone_edges)
    if obj is not None:
        out["object"] = object_reference(obj)
    return out


def _recorded(result, data: dict, source: str | None):
    """``result`` with what the file records and nothing recomputes: ``n_zones`` and ``timings``."""
    from dataclasses import replace

    n_zones = data.get("n_zones", [])
    if not isinstance(n_zones, list) or any(isinstance(z, bool) or not isinstance(z, int) or z < 0 for z in n_zones):
        raise InputError("n_zones must be a list of integers ≥ 0", source, "n_zones")
    timings = data.get("timings", {})
    if not isinstance(timings, dict):
        raise InputError("timings must be an object of seconds", source, "timings")
    for key in timings:
        _number(timings, key, source, "timings")
    return replace(result, n_zones=list(n_zones), timings={k: float(v) for k, v in timings.items()})


def icr_result_from_dict(data: Any, obj: Any, source: str | None = None, backend: str = "hull", tol: Any = None):
    """Rebuild an :class:`~icr_opt.icr.IcrResult` from the JSON of ``icr-opt solve --out`` (validated against ``obj``).

    Nothing stored is trusted that can be recomputed: ``Q_0`` of the grasp is
    recomputed by ``backend`` from the object, the grasp, the basis and the
    friction, and ``quality`` must agree with it, ``fraction`` must lie in
    ``(0, 1]`` and ``quality_threshold`` must equal ``fraction · Q_0`` (both to
    :data:`~icr_opt.tolerance.RESULT_RTOL`); regions are read by
    :func:`region_from_dict`.  ``n_zones``, ``timings`` and ``redundant`` are
    read as written.  A 3D object's result is read by
    :func:`icr_opt.three_d.icr.icr_result_3d_from_dict` after the same region
    checks.  Every disagreement is an :class:`~icr_opt.errors.InputError`
    naming the field.

    Returns
    -------
    IcrResult
        Equal to the result that was written: ``icr_result_to_dict`` of it
        gives the same JSON.
    """
    from dataclasses import replace

    from .backends import get_backend
    from .icr import RESULT_RTOL, RULES, IcrResult
    from .tolerance import DEFAULT
    from .wrench import contact_set

    tol = DEFAULT if tol is None else tol
    check_object_reference(data, obj, source)
    g = grasp_from_dict(_need(data, "grasp", source, ""), source).resolve(obj)
    regions = regions_from_dict(data, obj, g, source)
    if getattr(obj, "space_dim", 2) == 3:
        from .three_d.icr import icr_result_3d_from_dict

        res = icr_result_3d_from_dict(data, obj, source)
        return _recorded(replace(res, grasp=g, regions=regions), data, source)
    basis = _basis_from_dict(data, obj, source)
    quality = _number(data, "quality", source, "")
    threshold = _number(data, "quality_threshold", source, "")
    mu = _number(data, "friction", source, "", default=obj.friction)
    fraction = _number(data, "fraction", source, "", strict=True)
    rule, made_by = data.get("rule", "primitive"), data.get("backend", "hull")
    if rule not in RULES:
        raise InputError(f"unknown rule {rule!r} (one of {', '.join(RULES)})", source, "rule")
    if made_by not in ("hull", "conic"):
        raise InputError(f"unknown backend {made_by!r}", source, "backend")
    if fraction > 1:
        raise InputError(f"fraction must be in (0, 1], got {fraction:g}", source, "fraction")
    if threshold > quality:
        raise InputError(f"quality_threshold {threshold:.6g} is above the quality {quality:.6g}", source,
                         "quality_threshold")
    q0 = float(get_backend(backend).quality(contact_set(obj, g.pairs(), basis, mu), tol).quality)
    if q0 <= 0:
        raise InputError(f"the grasp is not force closure with friction {mu:g} (recomputed by {backend})", source,
                         "grasp")
    if not abs(quality - q0) <= RESULT_RTOL * q0:
        raise InputError(f"quality {quality:.9g} differs from Q0 = {q0:.9g} recomputed by {backend} from the object,"
                         f" grasp, basis and friction {mu:g}", source, "quality")
    if not abs(threshold - fraction * q0) <= RESULT_RTOL * q0:
        raise InputError(f"quality_threshold {threshold:.9g} is not fraction * Q0 = {fraction:g} * {q0:.9g}", source,
                         "quality_threshold")
    mq = _number(data, "min_quality", source, "", strict=True, default=None)
    if mq is not None and not abs(threshold - mq) <= RESULT_RTOL * q0:
        raise InputError(f"quality_threshold {threshold:.9g} is not the min_quality {mq:.9g} the result was asked for",
                         source, "quality_threshold")
    res = IcrResult(g, regions, quality, threshold, fraction, rule, made_by, basis, mu, min_quality=mq)
    return _recorded(res, data, source)


def search_to_dict(search) -> dict:
    """JSON form of a :class:`~icr_opt.search.SearchResult` (the ``search`` of a solve result).

    The initial grasp, ``quality`` and ``quality_at_fc``, iterations,
    restarts, timings, seed and contacts per link; the FC grasp is the
    result's ``grasp`` and is not repeated, the path and the centroid
    distances of every iteration are not stored.
    """
    return {
        "initial_grasp": grasp_to_dict(search.initial_grasp),
        "quality": float(search.quality),
        "quality_at_fc": float(search.quality_at_fc),
        "iterations": int(search.iterations),
        "restarts": int(search.restarts),
        "improve_rounds": int(search.improve_rounds),
        "seconds": float(search.seconds),
        "seed": int(search.seed),
        "contacts_per_link": [int(c) for c in search.contacts_per_link],
    }


def search_from_dict(data: Any, grasp: Grasp, obj: Any = None, source: str | None = None, where: str = "search"):
    """Rebuild a :class:`~icr_opt.search.SearchResult` whose FC grasp is ``grasp`` (the result's).

    Returns
    -------
    SearchResult
        With an empty ``path`` and ``centroid_distances`` (not stored);
        ``quality`` is ``quality_at_fc`` when the file predates that field.
    """
    from .search import SearchResult

    if not isinstance(data, dict):
        raise InputError("must be a JSON object", source, where)
    init = grasp_from_dict(_need(data, "initial_grasp", source, where), source)
    if obj is not None:
        init = init.resolve(obj)
    at_fc = _number(data, "quality_at_fc", source, where)
    cpl = _need(data, "contacts_per_link", source, where)
    if not isinstance(cpl, list):
        raise InputError("must be a list of integers ≥ 0", source, f"{where}.contacts_per_link")
    counts = tuple(_integer(c, source, f"{where}.contacts_per_link[{i}]") for i, c in enumerate(cpl))
    return SearchResult(grasp, init, _number(data, "quality", source, where, default=at_fc), at_fc,
                        _integer(_need(data, "iterations", source, where), source, f"{where}.iterations"),
                        _integer(_need(data, "restarts", source, where), source, f"{where}.restarts"),
                        _integer(_need(data, "improve_rounds", source, where), source, f"{where}.improve_rounds"),
                        _number(data, "seconds", source, where),
                        seed=_integer(_need(data, "seed", source, where), source, f"{where}.seed"),
                        contacts_per_link=counts)


def solution_to_dict(sol, obj: Any = None) -> dict:
    """JSON form of a :class:`~icr_opt.optimize.Solution` (what ``icr-opt solve --out`` writes).

    :func:`icr_result_to_dict` of the returned regions, the ``search`` (when
    there was one) and, when optimized, ``optimization``: the mode, budget,
    counts, the first FC grasp (``first_grasp``) and its whole result
    (``first``), and :meth:`Solution.summary`.
    """
    out = sol.icrs.to_dict(obj)  # a 3D result adds its own fields
    if sol.search is not None:
        out["search"] = search_to_dict(sol.search)
    if sol.optimize is not None:
        first = sol.first.to_dict(obj)
        first.pop("object", None)
        out["optimization"] = {"mode": sol.optimize, "budget": sol.budget, "evaluations": sol.evaluations,
                               "restarts": sol.restarts, "seconds": sol.seconds, "moves": dict(sol.moves),
                               "first_grasp": grasp_to_dict(sol.first.grasp), **sol.summary(), "first": first}
    return out


def solution_from_dict(data: Any, obj: Any, source: str | None = None, backend: str = "hull", tol: Any = None):
    """Rebuild the :class:`~icr_opt.optimize.Solution` of a ``solve --out`` result (see :func:`icr_result_from_dict`).

    Returns
    -------
    Solution
        Equal to the written one: :func:`solution_to_dict` of it gives the same JSON.
    """
    from .optimize import OPTIMIZE_MODES, Solution

    icrs = icr_result_from_dict(data, obj, source, backend, tol)
    opt = data.get("optimization")
    first = icrs
    if opt is not None:
        where = "optimization"
        if not isinstance(opt, dict):
            raise InputError("must be a JSON object", source, where)
        mode = _need(opt, "mode", source, where)
        if mode not in OPTIMIZE_MODES:
            raise InputError(f"unknown optimize mode {mode!r}", source, f"{where}.mode")
        first_data = _need(opt, "first", source, where)
        try:
            first = icr_result_from_dict(first_data, obj, source, backend, tol)
        except InputError as exc:
            raise InputError(exc.reason, source, f"{where}.first" + (f".{exc.field}" if exc.field else "")) from None
        moves = opt.get("moves", {})
        if not isinstance(moves, dict):
            raise InputError("must be an object of counts", source, f"{where}.moves")
        moves = {str(k): _integer(v, source, f"{where}.moves.{k}") for k, v in moves.items()}
    search = None
    if "search" in data:
        search = search_from_dict(data["search"], first.grasp, obj, source)
    if opt is None:
        return Solution(icrs, icrs, search)
    return Solution(icrs, first, search, mode, _integer(_need(opt, "evaluations", source, where), source,
                                                         f"{where}.evaluations", 1),
                    _integer(_need(opt, "restarts", source, where), source, f"{where}.restarts"),
                    _number(opt, "seconds", source, where), _number(opt, "budget", source, where, strict=True),
                    moves)


def certificate_to_dict(fc) -> dict:
    """JSON form of the certificate of a :class:`~icr_opt.backends.base.ForceClosureResult`.

    ``{"kind": "multipliers", "multipliers": [...]}`` proving FC,
    ``{"kind": "separating_direction", "direction": [...]}`` proving the
    opposite, or ``{"kind": "none"}``.
    """
    if fc.force_closure and fc.multipliers is not None:
        return {"kind": "multipliers", "multipliers": fc.multipliers.tolist()}
    if fc.direction is not None:
        return {"kind": "separating_direction", "direction": fc.direction.tolist()}
    return {"kind": "none"}


def analysis_to_dict(analysis, obj: Any = None, gates: dict | None = None) -> dict:
    """JSON form of a :class:`~icr_opt.analysis.GraspAnalysis` (``icr-opt certify --json``).

    At least ``force_closure`` and ``quality``; the friction used, the
    margin, rank, nearest facet, bounds and certificate; with ``obj`` the
    ``object`` name and contact points; ``gates`` when the CLI gates ran.
    """
    a = analysis
    out = {
        "force_closure": bool(a.force_closure),
        "quality": float(a.quality),
        "backend": a.backend,
        "basis": _basis_to_dict(a.basis),
        "grasp": grasp_to_dict(a.grasp, obj),
        "margin": float(a.fc.margin) if np.isfinite(a.fc.margin) else None,
        "rank": int(a.fc.rank),
        "dim": int(a.fc.dim),
        "nearest_facet": {
            "normal": None if a.q.normal is None else a.q.normal.tolist(),
            "offset": float(a.q.offset),
            "contacts": list(a.nearest_facet_contacts),
        },
        "quality_bounds": [float(a.q.lower), float(a.q.upper)],
        "certificate": certificate_to_dict(a.fc),
    }
    if a.facets is not None:
        out["n_facets"] = a.facets.n_facets
    mu = np.asarray(getattr(a.contact_set, "mu", []), dtype=float).ravel()
    if mu.size and np.all(mu == mu[0]):
        out["friction"] = float(mu[0])
    if hasattr(a, "cone_edges"):  # a 3D analysis (GraspAnalysis3D): the cone model
        out["space_dim"] = 3
        out["cone"] = "pyramid" if a.backend == "hull" else "circular"
        out["cone_edges"] = int(a.cone_edges) if a.backend == "hull" else None
        if a.backend == "conic" and a.fc.force_closure and a.fc.multipliers is not None:
            out["certificate"] = {"kind": "contact_forces", "forces": a.fc.multipliers.reshape(-1, 3).tolist()}
    if obj is not None:
        out["object"] = object_reference(obj)
    if gates is not None:
        out["gates"] = gates
    return out


def analysis_from_dict(data: Any, obj: Any, source: str | None = None, tol: Any = None):
    """Rebuild the :class:`~icr_opt.analysis.GraspAnalysis` of a ``certify --json`` result by certifying again.

    The grasp is certified again on ``obj`` with the backend, basis,
    friction and cone edges the file names; ``force_closure`` must agree and
    ``quality`` (relative) and ``margin`` (relative, or absolute below 1) must
    agree to :data:`~icr_opt.tolerance.RESULT_RTOL` (InputError naming the field
    otherwise).  ``gates`` is not read back:
    it is the verdict of command-line flags, given again to certify.

    Returns
    -------
    GraspAnalysis
        :func:`analysis_to_dict` of it gives the written JSON (but ``gates``).
    """
    from .analysis import analyze_grasp
    from .backends import backend_names
    from .icr import RESULT_RTOL
    from .tolerance import DEFAULT

    check_object_reference(data, obj, source)
    g = grasp_from_dict(_need(data, "grasp", source, ""), source).resolve(obj)
    backend = _need(data, "backend", source, "")
    if backend not in backend_names():
        raise InputError(f"unknown backend {backend!r} (one of {', '.join(backend_names())})", source, "backend")
    fc = _need(data, "force_closure", source, "")
    if not isinstance(fc, bool):
        raise InputError(f"must be true or false, got {json.dumps(fc)[:40]}", source, "force_closure")
    quality = _number(data, "quality", source, "")
    mu = _number(data, "friction", source, "", default=None)
    edges = data.get("cone_edges")
    edges = 8 if edges is None else _integer(edges, source, "cone_edges", 3)
    res = analyze_grasp(obj, g, backend=backend, basis=_basis_from_dict(data, obj, source), mu=mu,
                        tol=DEFAULT if tol is None else tol, cone_edges=edges)
    if res.force_closure != fc:
        raise InputError(f"force_closure {str(fc).lower()} differs from the recomputed verdict"
                         f" ({str(res.force_closure).lower()}, backend {backend})", source, "force_closure")
    if not abs(quality - res.quality) <= RESULT_RTOL * abs(res.quality):
        raise InputError(f"quality {quality:.9g} differs from Q = {res.quality:.9g} recomputed by {backend}", source,
                         "quality")
    margin = _number(data, "margin", source, "", low=-math.inf, default=None)
    if margin is not None:
        recomputed = float(res.fc.margin)
        if not (np.isfinite(recomputed) and abs(margin - recomputed) <= RESULT_RTOL * max(abs(recomputed), 1.0)):
            raise InputError(f"margin {margin:.9g} differs from {recomputed:.9g} recomputed by {backend}", source,
                             "margin")
    return res


def verify_to_dict(v, result: Any = None) -> dict:
    """JSON form of a :class:`~icr_opt.icr.VerifyResult` (``icr-opt verify --json``).

    ``v`` None stands for a result with an empty region (no grasp to test):
    ``n_grasps`` 0, ``worst_quality`` and ``worst_grasp`` null, ``ok`` true.
    With ``result``, ``empty_regions`` lists the contacts whose region is empty.
    """
    if v is None:
        out = {"n_grasps": 0, "n_endpoint_grasps": 0, "worst_quality": None, "worst_grasp": None, "failures": 0,
               "threshold": None if result is None else float(result.quality_threshold), "allowance": 0.0,
               "ok": True}
    else:
        out = {"n_grasps": v.n_grasps, "n_endpoint_grasps": v.n_endpoint_grasps, "worst_quality": v.worst_quality,
               "worst_grasp": grasp_to_dict(v.worst_grasp), "failures": v.failures, "threshold": v.threshold,
               "allowance": v.allowance, "ok": v.ok}
    if result is not None:
        out["empty_regions"] = [c for c, r in enumerate(result.regions) if r.size == 0]
    return out


def verify_from_dict(data: Any, source: str | None = None):
    """Rebuild a :class:`~icr_opt.icr.VerifyResult` from ``verify --json`` (None when no grasp was tested)."""
    from .icr import VerifyResult

    n = _integer(_need(data, "n_grasps", source, ""), source, "n_grasps")
    if n == 0:
        return None
    return VerifyResult(n, _integer(_need(data, "n_endpoint_grasps", source, ""), source, "n_endpoint_grasps"),
                        _number(data, "worst_quality", source, "", low=-math.inf),
                        grasp_from_dict(_need(data, "worst_grasp", source, ""), source),
                        _integer(_need(data, "failures", source, ""), source, "failures"),
                        _number(data, "threshold", source, ""), _number(data, "allowance", source, ""))


class _NumpyEncoder(json.JSONEncoder):
    def default(self, o):
        if isinstance(o, np.ndarray):
            return o.tolist()
        if isinstance(o, np.generic):
            return o.item()
        return super().default(o)


def dumps(data: Any) -> str:
    """JSON text (arrays and numpy scalars allowed; NaN refused)."""
    return json.dumps(data, cls=_NumpyEncoder, indent=2, allow_nan=False) + "\n"


def _create_beside(directory: Path, name: str) -> str:
    """Create a new empty file with a random name in ``directory``; return its path.

    Opened with mode ``0o666`` so that the kernel applies the process umask,
    exactly as for a file created by ``open(path, "w")`` (the process umask is
    never read or changed).
    """
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    for _ in range(100):
        tmp = directory / f".{name}.{secrets.token_hex(6)}.tmp{Path(name).suffix}"
        try:
            fd = os.open(tmp, flags, 0o666)
        except FileExistsError:
            continue
        os.close(fd)
        return str(tmp)
    raise FileExistsError(f"no free temporary name beside {name}")  # pragma: no cover


def check_output_path(path: str | os.PathLike) -> Path:
    """Refuse an output path that cannot be written (before any work is done); returns it as a Path.

    The directory must exist and be writable, and the target must not be a directory.
    """
    target = Path(path)
    directory = target.parent if str(target.parent) else Path(".")
    if not directory.is_dir():
        raise InputError("directory does not exist", str(directory))
    if target.is_dir():
        raise InputError("is a directory; give a file name", str(target))
    if not os.access(directory, os.W_OK | os.X_OK):
        raise InputError("cannot write here: permission denied", str(target))
    return target


def check_output_paths(paths) -> list:
    """:func:`check_output_path` of every path; two outputs to one file are refused too."""
    seen: dict = {}
    out = []
    for p in paths:
        target = check_output_path(p)
        key = os.path.realpath(target)
        if key in seen:
            raise InputError(f"is given as two outputs ({seen[key]} and {p})", str(p))
        seen[key] = str(p)
        out.append(target)
    return out


@contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a temporary path beside ``path``; on success it replaces ``path`` atomically.

    On any exception (including KeyboardInterrupt) the temporary file is
    removed and ``path`` is left as it was.  The new file gets the mode a
    plain ``open(path, "w")`` would give it (``0o666`` less the umask).
    """
    target = check_output_path(path)
    directory = target.parent if str(target.parent) else Path(".")
    try:
        tmp = _create_beside(directory, target.name)
    except OSError as exc:
        raise InputError(f"cannot write here: {exc.strerror or exc}", str(target)) from None
    try:
        yield tmp
        try:
            os.replace(tmp, target)
        except OSError as exc:
            raise InputError(f"cannot write: {exc.strerror}", str(target)) from None
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


@contextmanager
def atomic_paths(paths):
    """:func:`atomic_path` for several outputs at once: yields one temporary path per output.

    No output is replaced unless the whole ``with`` body succeeded (every
    temporary file written); on any exception every temporary is removed and
    every target is left as it was.
    """
    with ExitStack() as stack:
        yield [stack.enter_context(atomic_path(p)) for p in check_output_paths(paths)]


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` and flush it to disk (not atomic: for a temporary path of :func:`atomic_paths`)."""
    try:
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as exc:
        raise InputError(f"cannot write: {exc.strerror}", str(path)) from None


def write_outputs(writers) -> None:
    """Write several outputs all together or not at all.

    Parameters
    ----------
    writers : sequence of (path, write)
        ``write(tmp)`` renders one output to the temporary path it is given.

    Each output is rendered to a temporary file beside its target; only when
    every one succeeded do they replace their targets.  A failure is an
    InputError naming the output's path; no target is then touched.
    """
    writers = list(writers)
    if not writers:
        return
    with atomic_paths([p for p, _ in writers]) as tmps:
        for (path, write), tmp in zip(writers, tmps):
            try:
                write(tmp)
            except InputError as exc:
                raise InputError(exc.reason, str(path)) from None
            except OSError as exc:
                raise InputError(f"cannot write: {exc.strerror or exc}", str(path)) from None


def regions_csv(result, obj: Any) -> str:
    """CSV text of a result's regions (``solve --csv``): a header, then one row per region sample.

    2D: ``contact, link, index, x, y, nx, ny`` (samples in contour order from
    each region's ``start``); 3D: ``contact, link, index, x, y, z, nx, ny, nz``
    (vertices in index order).  Floats are written so that they read back
    exactly.
    """
    import csv
    import io as _io

    rows = result.csv_rows(obj)
    axes = ("x", "y", "z") if getattr(obj, "space_dim", 2) == 3 else ("x", "y")
    buf = _io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["contact", "link", "index", *axes, *(f"n{a}" for a in axes)])
    w.writerows(rows)
    return buf.getvalue()


def write_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` so that readers see the old file or the whole new one."""
    with atomic_path(path) as tmp:
        try:
            write_text(tmp, text)
        except InputError as exc:
            raise InputError(exc.reason, str(path)) from None
