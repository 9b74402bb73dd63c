"""The results of the region computation and of its re-test, for contours and meshes alike."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .grasp import Grasp
from .wrench import WrenchBasis

if TYPE_CHECKING:  # pragma: no cover
    from .model import ArticulatedObject

__all__ = ["IcrResult", "VerifyResult"]


@dataclass(frozen=True, eq=False)
class IcrResult:
    """Independent contact regions of one FC grasp.

    Attributes
    ----------
    grasp : Grasp
    regions : tuple of Region
        One per contact, in grasp order.
    quality : float
        ``Q_0`` of the grasp.
    quality_threshold : float
        ``q``: every grasp drawn from the regions has Q ≥ q.  Either
        ``fraction · Q_0`` or the absolute ``min_quality``.
    fraction : float
        ``q / Q_0``.
    rule, backend : str
    basis : WrenchBasis
    mu : float
        Friction used.
    n_zones : list of int
        Search zones per contact.
    timings : dict
        Seconds: ``zones`` (hull + zones), ``regions`` (qualification and
        runs), ``total``.
    min_quality : float or None
        The absolute threshold asked for, when ``q`` was set that way.
    """

    grasp: Grasp
    regions: tuple
    quality: float
    quality_threshold: float
    fraction: float
    rule: str
    backend: str
    basis: WrenchBasis
    mu: float
    n_zones: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    min_quality: float | None = None

    def __repr__(self) -> str:
        sizes = ", ".join(str(r.size) for r in self.regions)
        return (f"IcrResult(Q0={self.quality:.4g}, q={self.quality_threshold:.4g}, rule={self.rule!r},"
                f" backend={self.backend!r}, region sizes [{sizes}])")

    @property
    def sizes(self) -> list:
        """Number of samples of each region, in grasp order."""
        return [r.size for r in self.regions]

    @property
    def arc_lengths(self) -> list:
        """Arc length of each region, in grasp order."""
        return [float(r.arc_length) for r in self.regions]

    def to_dict(self, obj: ArticulatedObject | None = None) -> dict:
        """JSON form (``icr-opt solve --out``; :func:`icr_opt.io.icr_result_to_dict`, read back by
        :func:`icr_opt.io.icr_result_from_dict`)."""
        from .io import icr_result_to_dict

        return icr_result_to_dict(self, obj)

    def to_json(self, obj: ArticulatedObject | None = None) -> str:
        """:meth:`to_dict` as JSON text (``icr-opt verify`` reads it back)."""
        from .io import dumps

        return dumps(self.to_dict(obj))

    def csv_rows(self, obj: ArticulatedObject) -> list:
        """One row per region sample: ``(contact, link, index, x, y, nx, ny)``, regions in grasp order.

        Returns
        -------
        list of tuple
            Samples of each region in contour order from ``start``.
        """
        rows = []
        for c, r in enumerate(self.regions):
            L = obj.links[r.link]
            order = (r.start + np.arange(r.size)) % r.link_size if r.size else np.zeros(0, dtype=int)
            for j in order.tolist():
                rows.append((c, r.link, j, *L.points[j].tolist(), *L.normals[j].tolist()))
        return rows


@dataclass(frozen=True, eq=False)
class VerifyResult:
    """Outcome of :func:`verify_icrs`.

    Attributes
    ----------
    n_grasps : int
        Grasps re-tested (random ones plus end-point combinations).
    n_endpoint_grasps : int
    worst_quality : float
        Smallest Q seen.
    worst_grasp : Grasp
    failures : int
        Grasps with ``Q < threshold - allowance``.
    threshold : float
        ``q`` of the result.
    allowance : float
        Numerical allowance: the slack of the result's zone tests plus the
        accuracy of the Q re-computation (each at most ``tol.zone_rtol · q``).
    method : str
        How the grasps were re-tested, in words (e.g. ``"through certify_many in
        batches of 256 (Q of the friction pyramid of 8 edges by the hull
        backend)"``); empty when not recorded.
    """

    n_grasps: int
    n_endpoint_grasps: int
    worst_quality: float
    worst_grasp: Grasp
    failures: int
    threshold: float
    allowance: float = 0.0
    method: str = ""

    @property
    def ok(self) -> bool:
        """No tested grasp below ``threshold - allowance``; equivalently ``worst_quality ≥ threshold - allowance``."""
        return self.failures == 0

    @property
    def verdict(self) -> str:
        """One phrase that agrees with ``ok`` and with how ``worst_quality`` compares to ``threshold``."""
        if not self.ok:
            return "GUARANTEE VIOLATED"
        if self.worst_quality >= self.threshold:
            return "guarantee holds on every tested grasp"
        return (f"every tested grasp reaches q up to the numerical allowance (worst Q is"
                f" {self.threshold - self.worst_quality:.3g} below q, allowance {self.allowance:.3g})")

    def to_dict(self) -> dict:
        """JSON form (``icr-opt verify --json``; :func:`icr_opt.io.verify_to_dict`)."""
        from .io import verify_to_dict

        return verify_to_dict(self)
