"""Object files (2D; ``"dim": 3`` ones are read by :mod:`icr_opt.io.objects3d`) and the built-in examples."""

from __future__ import annotations

import json
import os
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..model import (
    ArticulatedObject,
    LoopJoint,
    area_centroid,
    link_from_ellipse,
    link_from_points,
    link_from_polygon,
    serial_object,
)
from .fields import _check_keys, _pair, _pairs, _relabel, _scalar, shown
from .files import dumps, parse_json, read_json

__all__ = ["object_from_dict", "builtin_examples", "all_examples", "builtin_example_text", "load_object"]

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


def object_from_dict(data: Any, source: str | None = None, default_name: str = "", base_dir: str | None = None):
    """Build an :class:`ArticulatedObject` from the parsed object JSON.

    ``"dim": 3`` data gives a 3D object (:func:`icr_opt.io.objects3d.object3d_from_dict`;
    mesh paths are relative to ``base_dir``).
    """
    if isinstance(data, dict) and "urdf" in data:  # a URDF with its configuration, friction, samples
        from ..urdf import urdf_from_dict

        return urdf_from_dict(data, source, base_dir)
    if isinstance(data, dict) and "dim" in data:
        from ..io.objects3d import is_3d_data, object3d_from_dict

        if is_3d_data(data):
            return object3d_from_dict(data, source, default_name, base_dir)
        if data["dim"] != 2 or isinstance(data["dim"], bool):
            raise InputError(f"dim must be 2 or 3, got {shown(data['dim'])}", source, "dim")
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
            raise InputError(f"joint type must be 'revolute' or 'prismatic', got {shown(kind)}", source,
                             f"{where}.type")
        _check_keys(jd, *_JOINT_KEYS[kind], source, where)
        parent = jd["parent"]
        if isinstance(parent, bool) or not isinstance(parent, int) or not 0 <= parent < i:
            raise InputError(f"parent must be an earlier link (0..{i - 1}), got {shown(parent)}", source,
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
            raise InputError(f"links must be a pair of link numbers [a, b], got {shown(pair)}", source,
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
    from ..examples.objects3d import EXAMPLES_3D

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
    from ..examples.objects3d import EXAMPLES_3D

    if name in EXAMPLES_3D:
        return dumps(EXAMPLES_3D[name])
    text = _builtin_text(name) if name in builtin_examples() else None
    if text is None:
        raise InputError(f"no built-in example of that name (built-ins: {', '.join(all_examples())})", name)
    return text if text.endswith("\n") else text + "\n"


def load_object(path_or_name: str | os.PathLike, *, joint_positions=None, surface_samples: int | None = None):
    """Load an object from a JSON or URDF file, or a built-in example by name (see ``icr-opt examples``).

    ``joint_positions`` ``{joint name: value}`` poses a URDF object
    (:func:`icr_opt.urdf.load_urdf`); ``surface_samples`` N puts every link's
    candidate contacts of a 3D object at about N surface samples
    (:mod:`icr_opt.surface_samples`).
    """
    if Path(path_or_name).suffix.lower() == ".urdf":
        from ..urdf import load_urdf

        return load_urdf(path_or_name, joint_positions=joint_positions, surface_samples=surface_samples)
    if joint_positions:
        raise InputError("joint positions pose URDF objects only (an object file is given at its configuration)",
                         str(path_or_name), "joint_positions")
    obj = _load_object(path_or_name)
    if surface_samples is not None:
        from ..mesh import MeshLink
        from ..surface_samples import with_surface_samples

        if not all(isinstance(L, MeshLink) for L in obj.links):  # samples lie on meshes
            raise InputError("surface samples apply to 3D (mesh) objects only", str(path_or_name), "surface_samples")

        obj = with_surface_samples(obj, surface_samples, str(path_or_name))
    return obj


def _load_object(path_or_name: str | os.PathLike) -> ArticulatedObject:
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
        from ..examples.objects3d import EXAMPLES_3D, load_example_3d

        if name in EXAMPLES_3D:
            return load_example_3d(name)
        known = ", ".join(all_examples())
        raise InputError(f"no such file, and no built-in example of that name (built-ins: {known})", name)
    return object_from_dict(parse_json(text), f"<built-in {name}>", name)
