"""Reading 3D object JSON (``"dim": 3``) and 3D grasp points (see ``docs/three_d.md``).

Object file::

    {"name": "hinged_box", "dim": 3, "friction": 0.5, "origin": [x, y, z],
     "links": [
       {"mesh": "box.obj"},
       {"box": {"extents": [2, 1, 0.2], "center": [1, 0, 0.6]}, "subdivisions": 2,
        "joint": {"type": "revolute", "parent": 0, "at": [0, 0, 0.5], "axis": [0, 1, 0]}},
       {"mesh": {"vertices": [[0, 0, 0], ...], "faces": [[0, 1, 2], ...]},
        "joint": {"type": "prismatic", "parent": 0, "axis": [1, 0, 0]}}]}

``mesh`` is a path relative to the JSON file (OBJ, STL or PLY, read by
trimesh) or inline ``vertices``/``faces``; ``box``, ``cylinder``, ``sphere``
and ``capsule`` are made by ``trimesh.creation``
(:func:`icr_opt.mesh.mesh_from_primitive`).  ``surface_samples``
N puts the link's candidate contacts at about N evenly spaced surface
points instead of its vertices (:mod:`icr_opt.surface_samples`).  A link's
``name`` lets a contact say ``{"link": "lid", ...}``.  ``subdivisions``
(default 0) splits every triangle into four that many times.  ``origin``
defaults to link 0's volume centroid.  ``description`` and
``default_contacts`` are optional.  ``loops`` (closed chains) are refused.
"""

from __future__ import annotations

import os
from typing import Any

from ..errors import InputError
from ..mesh import MAX_SUBDIVISIONS, PRIMITIVES, mesh_from_file, mesh_from_primitive, mesh_link, subdivide
from ..object3d import JOINT_TYPES, Joint3D, Object3D
from .fields import _check_keys, _number_rows, _scalar, _vector

__all__ = ["is_3d_data", "object3d_from_dict"]

_KEYS = {"name", "description", "dim", "friction", "origin", "links", "default_contacts", "loops", "torsion"}
_LINK_KINDS = ("mesh",) + PRIMITIVES
_LINK_KEYS = set(_LINK_KINDS) | {"subdivisions", "joint", "name", "surface_samples", "torsion"}
_JOINT_KEYS = {"type", "parent", "axis", "at"}


def is_3d_data(data: Any) -> bool:
    """True when parsed object JSON declares ``"dim": 3``."""
    return isinstance(data, dict) and data.get("dim") == 3 and not isinstance(data.get("dim"), bool)


def _joint(jd, i: int, n_before: int, src) -> Joint3D:
    where = f"links[{i}].joint"
    _check_keys(jd, _JOINT_KEYS, {"type", "parent", "axis"}, src, where)
    kind = jd["type"]
    if kind not in JOINT_TYPES:
        raise InputError(f"unknown joint type {kind!r} (one of {', '.join(JOINT_TYPES)})", src, f"{where}.type")
    parent = jd["parent"]
    if isinstance(parent, bool) or not isinstance(parent, int) or not 0 <= parent < n_before:
        raise InputError(f"parent must be an earlier link (0..{n_before - 1}), got {parent!r}", src, f"{where}.parent")
    axis = _vector(jd["axis"], 3, src, f"{where}.axis")
    if not any(axis):
        raise InputError("axis must not be zero", src, f"{where}.axis")
    if kind == "revolute":
        if "at" not in jd:
            raise InputError("a revolute joint needs 'at' (a point on its axis)", src, where)
        at = _vector(jd["at"], 3, src, f"{where}.at")
    else:
        if "at" in jd:
            raise InputError("a prismatic joint takes no 'at'", src, f"{where}.at")
        at = [0.0, 0.0, 0.0]
    try:
        return Joint3D(kind, parent, axis, at)
    except InputError as exc:
        raise InputError(exc.reason, src, f"{where}.{exc.field.split('.')[-1]}" if exc.field else where) from None


def _link(ld, i: int, src, base_dir: str | None):
    where = f"links[{i}]"
    _check_keys(ld, _LINK_KEYS, set(), src, where)
    kinds = [k for k in _LINK_KINDS if k in ld]
    if len(kinds) != 1:
        raise InputError(f"give exactly one of {', '.join(repr(k) for k in _LINK_KINDS)}", src, where)
    kind = kinds[0]
    spec = ld[kind]
    fw = f"{where}.{kind}"
    if kind == "mesh":
        if isinstance(spec, str):
            if base_dir is None and not os.path.isabs(spec):
                raise InputError("a mesh path needs an object file to be relative to", src, fw)
            path = spec if os.path.isabs(spec) else os.path.join(base_dir, spec)
            link = mesh_from_file(path, fw, src)
        elif isinstance(spec, dict):
            _check_keys(spec, {"vertices", "faces"}, {"vertices", "faces"}, src, fw)
            V, F = spec["vertices"], spec["faces"]
            if not isinstance(V, list) or not all(isinstance(r, list) for r in V):
                raise InputError("must be a list of [x, y, z] rows", src, f"{fw}.vertices")
            rows = _number_rows(V, 3) if V else None   # whole-array check; walked only to word an error
            if rows is None:
                rows = [_vector(r, 3, src, f"{fw}.vertices[{j}]") for j, r in enumerate(V)]
            if not isinstance(F, list) or not all(isinstance(r, list) and len(r) == 3 and all(
                    isinstance(x, int) and not isinstance(x, bool) for x in r) for r in F):
                raise InputError("must be a list of [a, b, c] integer vertex indices", src, f"{fw}.faces")
            link = mesh_link(rows, F, fw, src)
        else:
            raise InputError("must be a file path or {'vertices': ..., 'faces': ...}", src, fw)
    else:
        link = mesh_from_primitive(kind, spec, fw, src)
    sub = ld.get("subdivisions", 0)
    if isinstance(sub, bool) or not isinstance(sub, int) or not 0 <= sub <= MAX_SUBDIVISIONS:
        raise InputError(f"subdivisions must be an integer in 0..{MAX_SUBDIVISIONS}, got {sub!r}", src,
                         f"{where}.subdivisions")
    if sub:
        link = subdivide(link, sub, f"{where}.subdivisions", src)
    if "surface_samples" in ld:  # contacts anywhere on the surface, not only at vertices
        from ..surface_samples import sample_surface

        link = sample_surface(link, ld["surface_samples"], f"{where}.surface_samples", src)
    return link


def _torsion(data: dict, links_data: list, source) -> tuple | None:
    """Each link's soft-finger ``γ``: its own ``torsion``, else the object's, else 0; None when none is given."""
    def gamma(d, where):
        v = _scalar(d["torsion"], source, where)
        if v < 0:
            raise InputError(f"torsion must be ≥ 0 (a length; 0: point contacts), got {v:g}", source, where)
        return v

    default = gamma(data, "torsion") if "torsion" in data else 0.0
    own = [gamma(ld, f"links[{i}].torsion") if "torsion" in ld else None for i, ld in enumerate(links_data)]
    if "torsion" not in data and all(g is None for g in own):
        return None
    return tuple(default if g is None else g for g in own)


def object3d_from_dict(data: Any, source: str | None = None, default_name: str = "",
                       base_dir: str | None = None) -> Object3D:
    """Build an :class:`~icr_opt.object3d.Object3D` from parsed ``"dim": 3`` JSON.

    ``base_dir`` is the directory mesh paths are relative to (the JSON
    file's); None refuses relative paths.
    """
    _check_keys(data, _KEYS, {"friction", "links", "dim"}, source, "")
    if data["dim"] != 3 or isinstance(data["dim"], bool):
        raise InputError(f"dim must be 3 here, got {data['dim']!r}", source, "dim")
    if "loops" in data:
        raise InputError("closed kinematic chains (loops) are not supported for 3D objects yet", source, "loops")
    name = data.get("name", default_name)
    if not isinstance(name, str):
        raise InputError("name must be a string", source, "name")
    mu = _scalar(data["friction"], source, "friction")
    if mu < 0:
        raise InputError(f"friction must be ≥ 0 (0: frictionless), got {mu:g}", source, "friction")
    links_data = data["links"]
    if not isinstance(links_data, list) or not links_data:
        raise InputError("links must be a non-empty list", source, "links")
    links, joints = [], []
    for i, ld in enumerate(links_data):
        links.append(_link(ld, i, source, base_dir))
        if i == 0:
            if "joint" in ld:
                raise InputError("link 0 is the root and takes no joint", source, "links[0].joint")
            joints.append(None)
        else:
            if "joint" not in ld:
                raise InputError("every link but link 0 needs a 'joint'", source, f"links[{i}]")
            joints.append(_joint(ld["joint"], i, i, source))
    origin = None
    if "origin" in data:
        origin = _vector(data["origin"], 3, source, "origin")
    dc = data.get("default_contacts")
    if dc is not None and not (isinstance(dc, list) and all(isinstance(c, int) and not isinstance(c, bool) for c in dc)):
        raise InputError("default_contacts must be a list of integers", source, "default_contacts")
    names = {}
    for i, ld in enumerate(links_data):
        if "name" in ld:
            if not isinstance(ld["name"], str) or ld["name"] in names:
                raise InputError("a link name must be a string, and unique", source, f"links[{i}].name")
            names[ld["name"]] = i
    torsion = _torsion(data, links_data, source)
    try:
        return Object3D(tuple(links), tuple(joints), mu, origin, name, None if dc is None else tuple(dc),
                        names or None, torsion)
    except InputError as exc:
        raise InputError(exc.reason, source, exc.field) from None
