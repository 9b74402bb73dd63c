"""Grasps: which boundary samples the fingers touch.

A contact is ``(link, index)``: a 0-based link and a 0-based index into that
link's contour.  A contact read from a file may instead give a ``point``; it
is snapped to the nearest sample of its link by :meth:`Grasp.resolve`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np

from .errors import InputError
from .model import ArticulatedObject

__all__ = ["Contact", "Grasp", "unreachable_contacts", "check_reachable"]


@dataclass(frozen=True)
class Contact:
    """One finger contact.

    Attributes
    ----------
    link : int
    index : int or None
        Boundary sample index (None until a ``point`` is snapped).
    point : tuple of float, optional
        Requested position, when given instead of ``index``.
    snap_distance : float
        Distance from ``point`` to the sample it was snapped to (0 otherwise).
    torsion : float, optional
        Soft finger: this contact's ``γ`` (a grasp file's ``"torsion"``), used by
        :func:`~icr_opt.analysis.analyze_grasp` when it is given no ``torsion``; None: the object's.
    """

    link: int
    index: int | None = None
    point: tuple | None = None
    snap_distance: float = 0.0
    torsion: float | None = None


def _is_int(v) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


class Grasp:
    """An ordered list of contacts.

    ``Grasp([(0, 17), (1, 3)])`` builds a grasp from ``(link, index)`` pairs.
    The JSON forms of a grasp file work too: ``Grasp({"contacts": [...]})`` or
    a list of ``{"link": 0, "index": 17}`` / ``{"link": 1, "point": [x, y]}``
    dicts (points are snapped by :meth:`resolve`), and :class:`Contact`
    objects.  ``source`` names the file the grasp came from, for error
    messages.
    """

    __slots__ = ("contacts", "source")

    def __init__(self, contacts: Iterable, source: str | None = None):
        items = []
        if isinstance(contacts, dict):
            if "contacts" not in contacts:
                raise InputError("a grasp dict needs a 'contacts' list", source, "contacts")
            contacts = contacts["contacts"]
        try:
            contacts = list(contacts)
        except TypeError:
            raise InputError(f"a grasp is a list of (link, index) pairs, got {contacts!r}", source, "contacts") from None
        for c in contacts:
            if isinstance(c, Contact):
                items.append(c)
                continue
            if isinstance(c, dict):
                unknown = sorted(set(c) - {"link", "index", "point"})
                if unknown or "link" not in c or ("index" in c) == ("point" in c):
                    raise InputError(f"a contact dict has 'link' and exactly one of 'index' and 'point', got {c!r}",
                                     source, "contacts")
                point = c.get("point")
                items.append(Contact(c["link"], c.get("index"), None if point is None else tuple(point)))
                continue
            try:
                link, index = c
            except (TypeError, ValueError):
                raise InputError(f"a contact must be a (link, index) pair, got {c!r}", source, "contacts") from None
            items.append(Contact(link, index))
        for i, c in enumerate(items):
            if not _is_int(c.link) and not isinstance(c.link, str):
                raise InputError(f"link must be an integer or a link name, got {c.link!r}", source,
                                 f"contacts[{i}].link")
            if c.index is not None and not _is_int(c.index):
                raise InputError(f"index must be an integer, got {c.index!r}", source, f"contacts[{i}].index")
            if c.index is None and c.point is None:
                raise InputError("a contact needs an index or a point", source, f"contacts[{i}]")
        self.contacts = tuple(items)
        self.source = source

    def __len__(self) -> int:
        return len(self.contacts)

    def __iter__(self):
        return iter(self.pairs())

    def __repr__(self) -> str:
        return f"Grasp({self.pairs() if self.is_resolved else list(self.contacts)!r})"

    def __eq__(self, other) -> bool:
        return isinstance(other, Grasp) and self.contacts == other.contacts

    def __hash__(self) -> int:
        return hash(self.contacts)

    @property
    def is_resolved(self) -> bool:
        """True when every contact has an index."""
        return all(c.index is not None for c in self.contacts)

    def pairs(self) -> list[tuple[int, int]]:
        """``[(link, index), …]`` (requires a resolved grasp)."""
        if not self.is_resolved:
            raise InputError("grasp has contacts given by point; resolve it against an object first", self.source)
        return [(int(c.link), int(c.index)) for c in self.contacts]

    def links(self) -> np.ndarray:
        """Link of each contact, shape (k,)."""
        return np.array([c.link for c in self.contacts], dtype=int)

    def resolve(self, obj: ArticulatedObject) -> "Grasp":
        """Check every contact against ``obj`` and snap points to the nearest sample."""
        out = []
        for i, c in enumerate(self.contacts):
            if isinstance(c.link, str):  # a link named in the object (a URDF's link names)
                c = Contact(_link_by_name(obj, c.link, self.source, f"contacts[{i}].link"), c.index, c.point,
                            c.snap_distance, c.torsion)
            if not 0 <= c.link < obj.n_links:
                raise InputError(f"link {c.link} does not exist (the object has links 0..{obj.n_links - 1})",
                                 self.source, f"contacts[{i}].link")
            L = obj.links[c.link]
            if c.index is not None:
                if not 0 <= c.index < L.size:
                    raise InputError(f"index {c.index} is out of range (link {c.link} has points 0..{L.size - 1})",
                                     self.source, f"contacts[{i}].index")
                if type(c.link) is int and type(c.index) is int:  # already plain ints: the contact is immutable
                    out.append(c)
                else:
                    out.append(Contact(int(c.link), int(c.index), c.point, c.snap_distance, c.torsion))
            else:
                try:
                    p = np.asarray(c.point, dtype=float)
                except (TypeError, ValueError):
                    p = np.zeros(0)
                if getattr(obj, "space_dim", 2) == 3:  # a 3D object: snap to the nearest mesh vertex
                    if p.shape != (3,) or not np.all(np.isfinite(p)):
                        raise InputError(f"point must be three finite numbers [x, y, z], got {c.point!r}",
                                         self.source, f"contacts[{i}].point")
                elif p.shape != (2,) or not np.all(np.isfinite(p)):
                    raise InputError(f"point must be two finite numbers [x, y], got {c.point!r}", self.source,
                                     f"contacts[{i}].point")
                j, dist = L.nearest_index(p)
                out.append(Contact(int(c.link), j, tuple(float(x) for x in c.point), dist, c.torsion))
        return Grasp(out, self.source)

    def to_dict(self, obj: ArticulatedObject | None = None) -> dict:
        """JSON form; with ``obj``, each contact also carries its point and normal (:func:`icr_opt.io.grasp_to_dict`)."""
        from .io import grasp_to_dict

        return grasp_to_dict(self, obj)


def _link_by_name(obj, name: str, source, where: str) -> int:
    """The index of the link called ``name`` in ``obj.link_names``."""
    names = getattr(obj, "link_names", None) or {}
    if name not in names:
        known = ", ".join(sorted(names)) or "none: give the link's index"
        raise InputError(f"no link named {name!r} (names: {known})"[:300], source, where)
    if names[name] is None:
        raise InputError(f"link {name!r} has no geometry (collision or visual) to touch", source, where)
    return int(names[name])


def unreachable_contacts(obj: ArticulatedObject, grasp: Grasp) -> list:
    """Contacts of a resolved ``grasp`` on unreachable samples (docs/concepts.md §8).

    Returns
    -------
    list of (int, int, int, int)
        ``(position in the grasp, link, index, link it lies inside)`` for each
        buried contact, in grasp order; empty when every contact is reachable.
    """
    out = []
    for c, (link, index) in enumerate(grasp.pairs()):
        inside = int(obj.buried_in(link)[index])
        if inside >= 0:
            out.append((c, link, index, inside))
    return out


def check_reachable(obj: ArticulatedObject, grasp: Grasp) -> None:
    """InputError naming the first contact of ``grasp`` (resolved) that no finger can reach.

    The message names the contact, its sample and the link it lies inside,
    and how to accept it anyway (``allow_unreachable=True``; on the command
    line ``--allow-unreachable``).
    """
    bad = unreachable_contacts(obj, grasp)
    if bad:
        c, link, index, inside = bad[0]
        more = f" ({len(bad) - 1} more contact(s) too)" if len(bad) > 1 else ""
        raise InputError(f"contact {c} (link {link}, index {index}) lies inside link {inside}, where no finger can"
                         f" reach{more}; pass allow_unreachable=True to accept it", grasp.source,
                         f"contacts[{c}]")
