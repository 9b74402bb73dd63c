"""Grasp files: ``{"contacts": [{"link": 0, "index": 17}, {"link": 1, "point": [x, y]}, ...]}``."""

from __future__ import annotations

import os
from typing import Any

from ..errors import InputError
from ..grasp import Contact, Grasp
from ..model import ArticulatedObject
from .fields import _check_keys, _coordinates, _scalar, shown
from .files import read_json

__all__ = ["grasp_to_dict", "grasp_from_dict", "result_grasp_rows", "load_grasp"]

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
        if c.torsion is not None:
            row["torsion"] = float(c.torsion)
        rows.append(row)
    return {"contacts": rows}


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
        _check_keys(row, {"link", "index", "point", "torsion"} | _WRITTEN_CONTACT_FIELDS, {"link"}, source, where)
        requested, snap, torsion = None, 0.0, None
        if "torsion" in row:  # a soft finger's γ (a length ≥ 0)
            torsion = _scalar(row["torsion"], source, f"{where}.torsion", "torsion")
            if torsion < 0:
                raise InputError(f"torsion must be ≥ 0 (a length; 0: a point contact), got {torsion:g}", source,
                                 f"{where}.torsion")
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
        if isinstance(link, bool) or not isinstance(link, (int, str)) or link == "":
            raise InputError(f"link must be an integer or a link name, got {shown(link)}", source,
                             f"{where}.link")
        if "index" in row:
            idx = row["index"]
            if isinstance(idx, bool) or not isinstance(idx, int):
                raise InputError(f"index must be an integer, got {shown(idx)}", source, f"{where}.index")
            contacts.append(Contact(link, idx, requested, snap, torsion))
        else:
            contacts.append(Contact(link, None, _coordinates(row["point"], source, f"{where}.point", "point"),
                                    torsion=torsion))
    return Grasp(contacts, source)


def result_grasp_rows(g: Any) -> Any:
    """The ``grasp`` of a result file reduced to a grasp file's fields (``link``, ``index``)."""
    if isinstance(g, dict) and isinstance(g.get("contacts"), list):
        return {"contacts": [{k: v for k, v in c.items() if k in ("link", "index")} if isinstance(c, dict) else c
                             for c in g["contacts"]]}
    return g


def load_grasp(path: str | os.PathLike, obj: ArticulatedObject | None = None) -> Grasp:
    """Load a grasp file; also accepts a result file of ``icr-opt solve`` or ``certify --json`` (its ``grasp``).

    With ``obj`` the grasp comes resolved on it (:meth:`Grasp.resolve`: a ``point`` contact snapped to its
    link's nearest sample), as the command line reads ``certify OBJECT GRASP`` and ``solve --grasp``.
    """
    data = read_json(path)
    if isinstance(data, dict) and "grasp" in data and "contacts" not in data:
        g = grasp_from_dict(data["grasp"], f"{path} (grasp)")
    else:
        g = grasp_from_dict(data, str(path))
    return g if obj is None else g.resolve(obj)
