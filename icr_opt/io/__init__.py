"""Reading objects and grasps from JSON, writing results; files written atomically.

The schema only: nothing here runs an algorithm.  Reading a result back checks it
against its object (``Q_0`` and ``q`` recomputed): :mod:`icr_opt.results_check`.
Modules: :mod:`~icr_opt.io.files` (JSON text, atomic writes), :mod:`~icr_opt.io.fields`
(field checks), :mod:`~icr_opt.io.objects`, :mod:`~icr_opt.io.grasps`, :mod:`~icr_opt.io.results`.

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

from .fields import is_finite_number
from .files import (
    MAX_JSON_BYTES,
    atomic_path,
    atomic_paths,
    check_output_path,
    check_output_paths,
    dumps,
    parse_json,
    read_json,
    read_user_file,
    write_atomic,
    write_outputs,
    write_text,
)
from .grasps import grasp_from_dict, grasp_to_dict, load_grasp, result_grasp_rows
from .objects import all_examples, builtin_example_text, builtin_examples, load_object, object_from_dict
from .results import (
    analysis_to_dict,
    certificate_to_dict,
    check_object_reference,
    icr_result_to_dict,
    object_reference,
    region_to_dict,
    regions_csv,
    search_to_dict,
    solution_to_dict,
    verify_to_dict,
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
    "is_finite_number",
]

#: The readers that check a result against its object; they live in :mod:`icr_opt.results_check`
#: (they run the algorithms) and are found here too, where they were first, on first use.
_CHECKED_READERS = frozenset({"region_from_dict", "regions_from_dict", "icr_result_from_dict", "search_from_dict",
                              "solution_from_dict", "analysis_from_dict", "verify_from_dict"})


def __getattr__(name: str):
    if name in _CHECKED_READERS:
        import importlib

        return getattr(importlib.import_module("icr_opt.results_check"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
