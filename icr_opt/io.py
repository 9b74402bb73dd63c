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
    "load_object",
    "object_from_dict",
    "load_grasp",
    "grasp_from_dict",
    "result_grasp_rows",
    "read_json",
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


def read_json(path: str | os.PathLike) -> Any:
    """Parse a JSON file; errors name the file (and line/column of a syntax error).

    Files above :data:`MAX_JSON_BYTES` and objects with a duplicate key (where
    ``json`` would silently keep the last value) are refused.
    """
    src = str(path)
    try:
        with open(path, "rb") as fh:
            size = os.fstat(fh.fileno()).st_size
            if size > MAX_JSON_BYTES:
                raise InputError(f"file of {size} bytes is above the limit of {MAX_JSON_BYTES} bytes", src)
            raw = fh.read(MAX_JSON_BYTES + 1)  # also bounds what a pipe or device can feed
        if len(raw) > MAX_JSON_BYTES:
            raise InputError(f"more than {MAX_JSON_BYTES} bytes, the limit for a JSON file", src)
        text = raw.decode("utf-8")
    except FileNotFoundError:
        raise InputError("no such file", src) from None
    except IsADirectoryError:
        raise InputError("is a directory, not a JSON file", src) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read: {exc}", src) from None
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
    """Built-in example objects: name -> one-line description."""
    out = {}
    for entry in sorted(resources.files("icr_opt.examples").iterdir(), key=lambda p: p.name):
        if entry.name.endswith(".json"):
            data = json.loads(entry.read_text(encoding="utf-8"))
            out[entry.name[:-5]] = data.get("description", "")
    return out


def _builtin_text(name: str) -> str | None:
    entry = resources.files("icr_opt.examples").joinpath(f"{name}.json")
    return entry.read_text(encoding="utf-8") if entry.is_file() else None


def builtin_example_text(name: str) -> str:
    """The object JSON of the built-in example ``name`` (``icr-opt examples NAME`` prints it).

    Returns
    -------
    str
        The file's text, ready to save and edit.
    """
    text = _builtin_text(name) if name in builtin_examples() else None
    if text is None:
        raise InputError(f"no built-in example of that name (built-ins: {', '.join(builtin_examples())})", name)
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
        known = ", ".join(list(builtin_examples()) + list(EXAMPLES_3D))
        raise InputError(f"no such file, and no built-in example of that name (built-ins: {known})", name)
    return object_from_dict(parse_json(text), f"<built-in {name}>", name)


#: Fields icr_opt itself adds to a written contact (``Grasp.to_dict(obj)``); a grasp
#: file may carry them, and a contact that has them is read by its ``index`` alone.
_WRITTEN_CONTACT_FIELDS = frozenset({"normal", "requested_point", "snap_distance"})


def grasp_from_dict(data: Any, source: str | None = None) -> Grasp:
    """Build a :class:`Grasp` from parsed grasp JSON (points are resolved later).

    A contact gives ``index`` or ``point``.  A contact written by icr_opt
    (with ``normal`` and possibly ``requested_point``/``snap_distance``
    beside its ``index`` and ``point``) is read back by its ``index``, so the
    ``grasp`` of any result is itself a valid grasp file.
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
        if isinstance(row, dict) and "index" in row and _WRITTEN_CONTACT_FIELDS & row.keys():
            # a contact as written by icr_opt (to_dict with the object): its index is
            # the contact, point/normal/snap fields are derived from it and ignored
            row = {k: row[k] for k in ("link", "index")}
        elif isinstance(row, dict) and _WRITTEN_CONTACT_FIELDS & row.keys():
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
            contacts.append(Contact(link, idx))
        else:
            p = row["point"]
            if isinstance(p, list) and len(p) == 3:  # a point on a 3D object
                pt = [_scalar(x, source, f"{where}.point[{i}]", "point") for i, x in enumerate(p)]
            else:
                pt = _pair(p, source, f"{where}.point", "point")
            contacts.append(Contact(link, None, tuple(pt)))
    return Grasp(contacts, source)


def result_grasp_rows(g: Any) -> Any:
    """The ``grasp`` of a result file reduced to a grasp file's fields (``link``, ``index``)."""
    if isinstance(g, dict) and isinstance(g.get("contacts"), list):
        return {"contacts": [{k: v for k, v in c.items() if k in ("link", "index")} if isinstance(c, dict) else c
                             for c in g["contacts"]]}
    return g


def load_grasp(path: str | os.PathLike) -> Grasp:
    """Load a grasp file; also accepts a result file of ``icr-opt solve`` (its ``grasp``)."""
    data = read_json(path)
    if isinstance(data, dict) and "grasp" in data and "contacts" not in data:
        return grasp_from_dict(result_grasp_rows(data["grasp"]), f"{path} (grasp)")
    return grasp_from_dict(data, str(path))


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


def write_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` so that readers see the old file or the whole new one."""
    with atomic_path(path) as tmp:
        try:
            write_text(tmp, text)
        except InputError as exc:
            raise InputError(exc.reason, str(path)) from None
