"""3D objects: mesh links, exact circular friction cones, ICRs on mesh surfaces (``docs/three_d.md``).

* :mod:`.mesh` – closed triangle meshes as links (trimesh for files and primitives)
* :mod:`.model` – :class:`Object3D`, revolute and prismatic joints
* :mod:`.wrench` – the 3D wrench map (transposed contact Jacobian), tangent frames, pyramids
* :mod:`.conic` – exact circular cones: FC by SOCP, Q with proven bounds (Clarabel)
* :mod:`.analysis` – certify a grasp with the ``hull`` or ``conic`` backend
* :mod:`.search`, :mod:`.icr` – find an FC grasp; regions on the mesh surfaces, and their re-test
* :mod:`.io` – ``"dim": 3`` object JSON
"""

from .analysis import GraspAnalysis3D, analyze_grasp_3d, resolve_grasp_3d
from .icr import IcrResult3D, compute_icrs_3d, verify_icrs_3d
from .io import is_3d_data, object3d_from_dict
from .mesh import MeshLink, mesh_from_file, mesh_from_primitive, mesh_link, subdivide
from .model import Joint3D, Object3D
from .search import find_fc_grasp_3d
from .wrench import DEFAULT_CONE_EDGES, ContactSet3D, contact_set_3d, force_maps, generalized_wrenches, tangent_frames

__all__ = [
    "DEFAULT_CONE_EDGES",
    "ContactSet3D",
    "GraspAnalysis3D",
    "IcrResult3D",
    "Joint3D",
    "MeshLink",
    "Object3D",
    "analyze_grasp_3d",
    "compute_icrs_3d",
    "contact_set_3d",
    "find_fc_grasp_3d",
    "force_maps",
    "generalized_wrenches",
    "is_3d_data",
    "mesh_from_file",
    "mesh_from_primitive",
    "mesh_link",
    "object3d_from_dict",
    "resolve_grasp_3d",
    "subdivide",
    "tangent_frames",
    "verify_icrs_3d",
]
