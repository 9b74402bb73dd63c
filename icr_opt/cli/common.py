"""What the subcommands of ``icr-opt`` share: progress lines, flags given, the basis, warnings on stderr."""

from __future__ import annotations

import sys

from ..errors import InputError
from ..tolerance import SNAP_WARN_FRACTION
from ..wrench import WrenchBasis

__all__ = ["Progress", "plural", "given", "basis", "fmt_vec", "is_3d", "refuse_cone_edges_2d", "warn_far_snaps",
           "use_file_backend", "load_cli_object"]


def plural(n: int, word: str, plural: str | None = None) -> str:
    """``"1 point"``, ``"3 points"``."""
    return f"{n} {word if n == 1 else (plural or word + 's')}"


def given(args, dest: str) -> bool:
    """Whether the flag of ``dest`` was given on the command line (see ``_Given`` in :mod:`icr_opt.cli`)."""
    return dest in (getattr(args, "given", None) or ())


def load_cli_object(args):
    """``load_object(args.object)`` with ``--joint-positions`` and ``--surface-samples``."""
    from ..io import load_object

    q = getattr(args, "joint_positions", None)
    if q is not None:
        from ..urdf import parse_joint_positions

        q = parse_joint_positions(q)
    return load_object(args.object, joint_positions=q, surface_samples=getattr(args, "surface_samples", None))


def basis(args) -> WrenchBasis:
    return WrenchBasis(args.basis, args.torque_length)


def fmt_vec(v) -> str:
    return "[" + ", ".join(f"{x:.6g}" for x in v) + "]"


def is_3d(obj) -> bool:
    """The object is a 3D one (meshes): its subcommand output and options differ."""
    return getattr(obj, "space_dim", 2) == 3


def use_file_backend() -> None:
    """The CLI only writes figure files: draw with matplotlib's non-interactive Agg backend.

    Process-wide state, so chosen here and never by the library.
    """
    import matplotlib

    matplotlib.use("Agg")


def refuse_cone_edges_2d(args, obj) -> None:
    """``--cone-edges`` shapes the friction pyramid of 3D objects; on a 2D object it would be ignored: refused."""
    if given(args, "cone_edges") and not is_3d(obj):
        raise InputError(f"applies to 3D objects only; {obj.name or 'this object'} is 2D, where each"
                         " friction cone is exactly its two edges", field="--cone-edges")


def warn_far_snaps(obj, grasp) -> None:
    """A warning on stderr for each ``point`` contact snapped far from where it was asked (see SNAP_WARN_FRACTION)."""
    import numpy as np

    far = [(c, contact) for c, contact in enumerate(grasp.contacts)
           if contact.point is not None and contact.snap_distance > 0]
    if not far:
        return
    every = np.vstack([L.points for L in obj.links])
    size = float(np.linalg.norm(np.ptp(every, axis=0)))
    for c, contact in far:
        pts = obj.links[contact.link].points
        spacing = float(np.max(np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1))) if pts.shape[1] == 2 else 0.0
        if contact.snap_distance > max(SNAP_WARN_FRACTION * size, spacing):
            where = f"{grasp.source}: " if grasp.source else ""
            print(f"icr-opt: warning: {where}contacts[{c}].point lies {contact.snap_distance:.4g} from link"
                  f" {contact.link}'s nearest sample (index {contact.index}), {contact.snap_distance / size:.0%} of"
                  f" the object's size {size:.4g}; it was snapped there (refuse such snaps with --max-snap D)",
                  file=sys.stderr)


class Progress:
    """Progress lines on stderr that never come before an error.

    Messages are held back and printed only once the stage they belong to
    has finished or reports periodic progress (a long search), so that a run
    failing early prints its error as the only line.  ``quiet`` drops them.
    """

    def __init__(self, quiet: bool):
        self.quiet = quiet
        self.pending: list = []

    def hold(self, msg: str) -> None:
        if not self.quiet:
            self.pending.append(msg)

    def say(self, msg: str | None = None) -> None:
        """Print held messages and then ``msg`` (None: only the held ones)."""
        if self.quiet:
            return
        for m in self.pending + ([] if msg is None else [msg]):
            print(m, file=sys.stderr, flush=True)
        self.pending = []

    def flush(self) -> None:
        """Print the held messages (their stage has finished)."""
        self.say(None)
