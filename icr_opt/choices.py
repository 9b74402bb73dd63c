"""The named choices and limits of the public API, in a module that imports nothing.

The command line's parser offers these (``--rule``, ``--measure``,
``--cone-edges``, ``--samples``, ``--backend both``) before any numerics is
loaded, so that ``icr-opt --help`` and a usage error cost no more than
``import numpy``.  Each name is still found where it was first defined
(``icr_opt.icr_zones.RULES``, ``icr_opt.measures.MEASURES``,
``icr_opt.wrench3d.MAX_CONE_EDGES`` and ``DEFAULT_CONE_EDGES``, ``icr_opt.icr.MAX_VERIFY_SAMPLES``,
``icr_opt.jobs.files.BOTH``): those modules import it from here.
"""

from __future__ import annotations

__all__ = ["BOTH", "DEFAULT_CONE_EDGES", "MAX_CONE_EDGES", "MAX_VERIFY_SAMPLES", "MEASURES", "RULES"]

#: The rules a boundary point may qualify by (see the module docstring of :mod:`icr_opt.icr`).
RULES = ("primitive", "cone", "paper")

#: The measure names; ``l1`` is the default and the paper's.
MEASURES = ("l1", "linf", "volume", "task")

#: Default number of edges of the inscribed friction pyramid (3D objects, the hull backend).
DEFAULT_CONE_EDGES = 8

#: Largest accepted ``cone_edges``.
MAX_CONE_EDGES = 4096

#: Largest number of random grasps :func:`icr_opt.icr.verify_icrs` draws (and of end-point grasps it tests).
MAX_VERIFY_SAMPLES = 1_000_000

#: The ``backend`` option value that is no backend: run the two of ``jobs.files.BOTH_BACKENDS`` side by side and
#: compare.
BOTH = "both"
