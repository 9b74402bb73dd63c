"""Built-in 3D examples, made with trimesh at load time (no mesh files are shipped).

Each example is object JSON (``"dim": 3``) built from primitives; names end
in ``_3d``.  ``icr-opt examples`` lists them with the 2D ones.
"""

from __future__ import annotations

__all__ = ["EXAMPLES_3D", "example_data_3d", "load_example_3d"]

_BOX = {"name": "box_3d", "dim": 3, "friction": 0.5,
        "description": "3D: a rigid box 1 × 0.6 × 0.4 (midpoint-subdivided 4 times)",
        "links": [{"box": {"extents": [1.0, 0.6, 0.4]}, "subdivisions": 4}],
        "default_contacts": [4]}

_CAN = {"name": "can_3d", "dim": 3, "friction": 0.4,
        "description": "3D: a rigid can (cylinder r = 0.35, h = 1.2, 32 sections, subdivided)",
        "links": [{"cylinder": {"radius": 0.35, "height": 1.2, "sections": 32}, "subdivisions": 2}],
        "default_contacts": [4]}

_HINGED = {"name": "hinged_3d", "dim": 3, "friction": 0.5,
           "description": "3D: two plates joined by a revolute hinge about the y axis",
           "links": [{"box": {"extents": [1.0, 0.8, 0.2], "center": [0.0, 0.0, 0.0]}, "subdivisions": 3},
                     {"box": {"extents": [1.0, 0.8, 0.2], "center": [1.1, 0.0, 0.0]}, "subdivisions": 3,
                      "joint": {"type": "revolute", "parent": 0, "at": [0.55, 0.0, 0.0], "axis": [0.0, 1.0, 0.0]}}],
           "default_contacts": [3, 2]}

_FINGER = {"name": "finger_3d", "dim": 3, "friction": 0.6,
           "description": "3D: a 3-link finger-like chain of capsules, revolute joints about z",
           "links": [{"capsule": {"radius": 0.15, "height": 0.7, "center": [0.0, 0.0, 0.0], "axis": [1, 0, 0]}},
                     {"capsule": {"radius": 0.13, "height": 0.5, "center": [0.9, 0.0, 0.0], "axis": [1, 0, 0]},
                      "joint": {"type": "revolute", "parent": 0, "at": [0.5, 0.0, 0.0], "axis": [0.0, 0.0, 1.0]}},
                     {"capsule": {"radius": 0.11, "height": 0.4, "center": [1.62, 0.0, 0.0], "axis": [1, 0, 0]},
                      "joint": {"type": "revolute", "parent": 1, "at": [1.3, 0.0, 0.0], "axis": [0.0, 0.0, 1.0]}}],
           "default_contacts": [3, 2, 2]}

_DRAWER = {"name": "drawer_3d", "dim": 3, "friction": 0.5,
           "description": "3D: a cabinet and a half-open drawer on a prismatic joint along x",
           "links": [{"box": {"extents": [1.0, 1.0, 0.8], "center": [0.0, 0.0, 0.0]}, "subdivisions": 3},
                     {"box": {"extents": [0.6, 0.7, 0.4], "center": [0.6, 0.0, 0.0]}, "subdivisions": 3,
                      "joint": {"type": "prismatic", "parent": 0, "axis": [1.0, 0.0, 0.0]}}],
           "default_contacts": [3, 2]}

#: name -> object JSON of the built-in 3D examples.
EXAMPLES_3D = {d["name"]: d for d in (_BOX, _CAN, _HINGED, _FINGER, _DRAWER)}


def example_data_3d(name: str) -> dict:
    """A copy of the JSON of built-in 3D example ``name``."""
    import copy

    return copy.deepcopy(EXAMPLES_3D[name])


def load_example_3d(name: str):
    """Build the built-in 3D example ``name`` (needs trimesh)."""
    from ..io.objects3d import object3d_from_dict

    return object3d_from_dict(example_data_3d(name), f"<built-in {name}>", name)
