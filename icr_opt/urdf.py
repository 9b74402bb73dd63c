"""Articulated 3D objects from URDF files (see ``docs/urdf.md``).

A URDF is read with yourdfpy (the ``urdf`` extra) and turned into the same
:class:`~icr_opt.object3d.Object3D` our ``"dim": 3`` JSON gives: mesh
links built by :func:`~icr_opt.mesh.mesh_link` (meshes through
trimesh), :class:`~icr_opt.object3d.Joint3D` joints, the root link's
volume centroid as the moment point.  Everything after loading (wrench
map, checks, backends, regions) is the 3D code path unchanged.

Conventions
-----------
* **Configuration.**  Every joint is at 0 unless ``joint_positions`` gives
  ``{name: value}`` (radians for revolute and continuous joints, length
  for prismatic ones; limits are not applied: statics needs none).  The
  object is built posed, in the frame of the root link.
* **Geometry.**  A link's ``<collision>`` elements, or its ``<visual>``
  ones when it has none: ``box``, ``cylinder`` (along the geometry frame's
  z, :func:`~icr_opt.mesh.mesh_from_primitive`'s 32 sections),
  ``sphere`` (icosphere level 2) and ``mesh`` (OBJ, STL or PLY; ``scale``
  applied first), each placed by its ``origin`` (xyz, then rpy) in the
  link frame.  Several geometries of one link are one link: their meshes
  are listed one after the other (vertices in the file's order).
* **Joints.**  ``revolute`` and ``continuous`` become revolute joints,
  ``prismatic`` a prismatic one, the axis (default ``x``) read in the joint
  frame; ``fixed`` merges the child into its parent (one rigid link, the
  child's geometry after the parent's own); ``floating``, ``planar`` and
  ``mimic`` joints are refused.
* **Link order.**  The root first, then depth first, each link's child
  joints in the order they appear in the file.  A link with no geometry
  and no geometry below it is left out (a contact naming it is refused);
  one that carries links with geometry is refused.
* **Names.**  :attr:`Object3D.link_names` maps every URDF link name to its
  index (a fixed child to the link it merged into), so a grasp may say
  ``{"link": "lid", "point": [x, y, z]}`` (a point in the root frame at the
  chosen configuration).
"""

from __future__ import annotations

import os
from collections.abc import Mapping

import numpy as np

from .errors import InputError
from .mesh import MeshLink, mesh_from_primitive, mesh_link
from .object3d import Joint3D, Object3D

__all__ = ["example_urdf", "load_urdf", "parse_joint_positions", "urdf_from_dict"]

_WRAPPER_KEYS = {"urdf", "joint_positions", "friction", "surface_samples", "origin", "name", "description"}

#: μ of a URDF object (URDF has no friction field): ``friction`` of an object file naming it, or ``--mu``.
DEFAULT_FRICTION = 0.5

_MOVING = {"revolute": "revolute", "continuous": "revolute", "prismatic": "prismatic"}


def _yourdfpy():
    try:
        import yourdfpy
    except ImportError as exc:  # pragma: no cover - exercised only without the extra
        raise InputError(f"URDF objects need yourdfpy ({exc}); install with: pip install \"icr_opt[urdf]\"") from None
    return yourdfpy


def example_urdf() -> str:
    """The path of the shipped example: a laptop whose lid turns on a hinge (``laptop.urdf``, OBJ collision meshes).

    Links ``base`` (with two ``feet`` fixed under it) and ``lid``; joint ``hinge`` (0: open about 109°,
    1.9: closed).
    """
    from importlib import resources

    return str(resources.files("icr_opt.examples").joinpath("laptop", "laptop.urdf"))


def parse_joint_positions(text: str, source: str = "--joint-positions") -> dict:
    """``"lid=0.5,tray=0.02"`` as ``{"lid": 0.5, "tray": 0.02}`` (the CLI's ``--joint-positions``)."""
    out = {}
    for item in (s.strip() for s in str(text).split(",")):
        name, eq, value = item.partition("=")
        try:
            x = float(value)
        except ValueError:
            x = float("nan")
        if not eq or not name.strip() or not np.isfinite(x):
            raise InputError(f"expected name=value pairs separated by commas, got {item!r}", source)
        if name.strip() in out:
            raise InputError(f"joint {name.strip()!r} is given twice", source)
        out[name.strip()] = x
    return out


def urdf_from_dict(data: dict, source: str | None = None, base_dir: str | None = None) -> Object3D:
    """An object file that names a URDF: ``{"urdf": "laptop.urdf", "joint_positions": {"hinge": 1.2},
    "friction": 0.5, "surface_samples": 2000, "origin": [x, y, z]}`` (all but ``urdf`` optional; the path
    relative to the file)."""
    extra = sorted(set(data) - _WRAPPER_KEYS)
    if extra:
        raise InputError(f"unknown field {extra[0]!r} (allowed: {', '.join(sorted(_WRAPPER_KEYS))})", source)
    path = data["urdf"]
    if not isinstance(path, str) or not path:
        raise InputError("must be the path of a URDF file", source, "urdf")
    if not os.path.isabs(path):
        if base_dir is None:
            raise InputError("a relative URDF path needs an object file to be relative to", source, "urdf")
        path = os.path.join(base_dir, path)
    q = data.get("joint_positions", {})
    if not isinstance(q, dict):
        raise InputError("must be an object {joint name: value}", source, "joint_positions")
    mu = data.get("friction", DEFAULT_FRICTION)
    if isinstance(mu, bool) or not isinstance(mu, (int, float)) or not np.isfinite(mu) or mu < 0:
        raise InputError(f"friction must be a finite number ≥ 0, got {mu!r}", source, "friction")
    origin = data.get("origin")
    if origin is not None and (not isinstance(origin, list) or len(origin) != 3 or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and np.isfinite(x) for x in origin)):
        raise InputError(f"origin must be three finite numbers [x, y, z], got {origin!r}"[:120], source, "origin")
    obj = load_urdf(path, joint_positions=q, friction=float(mu), surface_samples=data.get("surface_samples"),
                    origin=origin)
    name = data.get("name")
    if name is not None:
        if not isinstance(name, str):
            raise InputError("name must be a string", source, "name")
        obj = Object3D(obj.links, obj.joints, obj.friction, obj.origin, name, obj.default_contacts, obj.link_names,
                       obj.torsion)
    return obj


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """The 4×4 rotation by ``angle`` about the unit ``axis`` (Rodrigues)."""
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    M = np.eye(4)
    M[:3, :3] = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
    return M


def _mesh_path(filename: str, base_dir: str) -> str:
    """A URDF mesh filename as a path: ``file://`` dropped, ``package://pkg/rest`` looked up beside the file."""
    name = filename[len("file://"):] if filename.startswith("file://") else filename
    if name.startswith("package://"):
        rest = name[len("package://"):]
        tail = rest.split("/", 1)[1] if "/" in rest else rest
        for cand in (rest, tail):
            for d in (base_dir, os.path.dirname(base_dir)):
                if os.path.isfile(os.path.join(d, cand)):
                    return os.path.join(d, cand)
        return os.path.join(base_dir, tail)
    return name if os.path.isabs(name) else os.path.join(base_dir, name)


def _geometry_mesh(geom, where: str, source: str, base_dir: str) -> tuple[np.ndarray, np.ndarray]:
    """Vertices ``(V, 3)`` and faces ``(F, 3)`` of one URDF geometry in its own frame."""
    if geom is None:
        raise InputError("has no shape", source, where)
    if geom.box is not None:
        L = mesh_from_primitive("box", {"extents": [float(x) for x in np.ravel(geom.box.size)]}, where, source)
    elif geom.cylinder is not None:
        L = mesh_from_primitive("cylinder", {"radius": float(geom.cylinder.radius),
                                             "height": float(geom.cylinder.length)}, where, source)
    elif geom.sphere is not None:
        L = mesh_from_primitive("sphere", {"radius": float(geom.sphere.radius)}, where, source)
    elif geom.mesh is not None:
        from .mesh import mesh_arrays_from_file

        path = _mesh_path(geom.mesh.filename, base_dir)
        V, F = mesh_arrays_from_file(path, where, source)
        if geom.mesh.scale is not None:
            scale = np.broadcast_to(np.asarray(geom.mesh.scale, dtype=float).ravel(), (3,))
            if not np.all(np.isfinite(scale)) or np.any(scale == 0):
                raise InputError(f"mesh scale must be three finite non-zero numbers, got {geom.mesh.scale!r}",
                                 source, where)
            V = V * scale
        return V, F
    else:
        raise InputError("has no box, cylinder, sphere or mesh", source, where)
    return L.vertices, L.faces


def _link_mesh(link, pose: np.ndarray, source: str, base_dir: str) -> list:
    """``(V, F, where)`` of every geometry of a URDF link, vertices in the root frame."""
    kind, items = ("collision", link.collisions) if link.collisions else ("visual", link.visuals)
    out = []
    for k, item in enumerate(items):
        where = f"link {link.name!r} {kind}[{k}]"
        V, F = _geometry_mesh(item.geometry, where, source, base_dir)
        T = pose @ (np.eye(4) if item.origin is None else np.asarray(item.origin, dtype=float))
        out.append((V @ T[:3, :3].T + T[:3, 3], F, where))
    return out


def _merge(parts: list, source: str) -> MeshLink:
    """One :class:`MeshLink` of several closed meshes, each checked on its own (errors name the geometry)."""
    links = [mesh_link(V, F, where, source) for V, F, where in parts]
    if len(links) == 1:
        return links[0]
    # the same checks hold for the union of closed meshes; keep the winding of each part's inward normals
    V = np.concatenate([L.vertices for L in links])
    offsets = np.cumsum([0] + [L.size for L in links[:-1]])
    F = np.concatenate([(L.faces[:, ::-1] if L.inward_wound else L.faces) + o for L, o in zip(links, offsets)])
    return mesh_link(V, F, parts[0][2], source)


def _tree(robot, source: str):
    """``(root, children)``: the root link's name and each link's child joints in file order; checks the tree."""
    names = [L.name for L in robot.links]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise InputError(f"link {dup!r} is defined twice", source)
    known = set(names)
    children: dict = {n: [] for n in names}
    parent_of: dict = {}
    for j in robot.joints:
        for end in (j.parent, j.child):
            if end not in known:
                raise InputError(f"joint {j.name!r} names link {end!r}, which is not defined", source)
        if j.child in parent_of:
            raise InputError(f"joint {j.name!r}: link {j.child!r} is already the child of joint "
                             f"{parent_of[j.child].name!r} (a link has one parent; closed chains are not supported)",
                             source)
        parent_of[j.child] = j
        children[j.parent].append(j)
    roots = [n for n in names if n not in parent_of]
    if len(roots) != 1:
        raise InputError("the joints form a cycle (no root link)" if not roots else
                         f"the links do not form one tree: {len(roots)} root links ({', '.join(roots[:4])})", source)
    return roots[0], children


def load_urdf(path: str | os.PathLike, *, joint_positions: Mapping | None = None, friction: float = DEFAULT_FRICTION,
              surface_samples: int | None = None, origin=None) -> Object3D:
    """Read a URDF file as an :class:`~icr_opt.object3d.Object3D` (module docstring).

    Parameters
    ----------
    path : URDF file; mesh filenames are relative to its directory.
    joint_positions : ``{joint name: value}``, optional (0 for the others).
    friction : μ of the object (URDF has no friction field; default :data:`DEFAULT_FRICTION`).
    surface_samples : int, optional
        Sample each link's surface with about this many points
        (:func:`icr_opt.surface_samples.sample_surface`) instead of using
        its vertices.
    origin : ``(3,)``, optional
        The point the root's moments are taken about (default: the root link's volume centroid).
    """
    source = str(path)
    if not os.path.isfile(source):
        raise InputError("no such file", source)
    yourdfpy = _yourdfpy()
    try:
        urdf = yourdfpy.URDF.load(source, build_scene_graph=False, load_meshes=False,
                                  build_collision_scene_graph=False, load_collision_meshes=False)
    except Exception as exc:  # noqa: BLE001 - the XML parser and yourdfpy raise many kinds
        raise InputError(f"cannot read URDF: {type(exc).__name__}: {exc}".splitlines()[0], source) from None
    robot = urdf.robot
    base_dir = os.path.dirname(os.path.abspath(source))
    root, children = _tree(robot, source)
    by_name = {L.name: L for L in robot.links}
    q = dict(joint_positions or {})
    joint_names = {j.name: j for j in robot.joints}
    for name, value in q.items():
        if name not in joint_names:
            raise InputError(f"no joint named {name!r} (joints: {', '.join(sorted(joint_names))[:200]})", source,
                             "joint_positions")
        if joint_names[name].type not in _MOVING:
            raise InputError(f"joint {name!r} is {joint_names[name].type}: it has no position to set", source,
                             "joint_positions")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
            raise InputError(f"joint {name!r}: the position must be a finite number, got {value!r}", source,
                             "joint_positions")
    for j in robot.joints:
        if j.type not in _MOVING and j.type != "fixed":
            why = ("floating and planar joints are not supported (a free body is a separate object)"
                   if j.type in ("floating", "planar") else f"unknown joint type {j.type!r}")
            raise InputError(why, source, f"joint {j.name!r}")
        if j.mimic is not None:
            raise InputError(f"mimic joints are not supported (it couples {j.name!r} to {j.mimic.joint!r})",
                             source, f"joint {j.name!r}")

    def has_geometry(name: str) -> bool:
        L = by_name[name]
        return bool(L.collisions or L.visuals) or any(has_geometry(j.child) for j in children[name])

    def rigid_geometry(name: str) -> bool:  # its own, or a fixed child's
        L = by_name[name]
        return bool(L.collisions or L.visuals) or any(rigid_geometry(j.child) for j in children[name]
                                                      if j.type == "fixed")

    parts: list = []          # per object link, the (V, F, where) of its geometries
    joints: list = [None]
    names: dict = {}
    owner = {}                # URDF link name -> object link index

    def visit(name: str, pose: np.ndarray, index: int) -> None:
        names[name] = index
        owner[name] = index
        parts[index].extend(_link_mesh(by_name[name], pose, source, base_dir))
        for j in children[name]:
            if not has_geometry(j.child):
                names.update({n: None for n in _subtree(j.child)})
                continue
            frame = pose @ (np.eye(4) if j.origin is None else np.asarray(j.origin, dtype=float))
            if j.type == "fixed":
                visit(j.child, frame, index)
                continue
            axis = np.array([1.0, 0.0, 0.0]) if j.axis is None else np.asarray(j.axis, dtype=float).ravel()
            if axis.shape != (3,) or not np.all(np.isfinite(axis)) or not np.linalg.norm(axis) > 0:
                raise InputError(f"the axis must be three finite numbers, not all 0, got {j.axis!r}", source,
                                 f"joint {j.name!r}")
            axis = axis / np.linalg.norm(axis)
            value = float(q.get(j.name, 0.0))
            if _MOVING[j.type] == "revolute":
                motion = _axis_rotation(axis, value)
            else:
                motion = np.eye(4)
                motion[:3, 3] = value * axis
            if not rigid_geometry(j.child):
                raise InputError("has no geometry (collision or visual) but carries links that have; give it one "
                                 "or join them by fixed joints", source, f"link {j.child!r}")
            world_axis = frame[:3, :3] @ axis
            at = frame[:3, 3] if _MOVING[j.type] == "revolute" else np.zeros(3)
            joints.append(Joint3D(_MOVING[j.type], owner[name], world_axis, at))
            parts.append([])
            visit(j.child, frame @ motion, len(parts) - 1)

    def _subtree(name: str) -> list:
        return [name] + [n for j in children[name] for n in _subtree(j.child)]

    if not rigid_geometry(root):
        raise InputError("the root link has no geometry (collision or visual): give it one, or make the link it "
                         "carries the root", source, f"link {root!r}")
    parts.append([])
    visit(root, np.eye(4), 0)
    links = [_merge(p, source) for p in parts]
    if surface_samples is not None:
        from .surface_samples import sample_surface

        links = [sample_surface(L, surface_samples, f"link {next(n for n, i in names.items() if i == k)!r}", source)
                 for k, L in enumerate(links)]
    try:
        return Object3D(tuple(links), tuple(joints), friction, origin, robot.name or "", None, names)
    except InputError as exc:
        raise InputError(exc.reason, source, exc.field) from None
