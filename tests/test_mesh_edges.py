"""mesh_link's edges from integer keys: the adjacency of every vertex, and the edge a broken mesh names."""

from __future__ import annotations

import numpy as np
import pytest

from icr_opt.errors import InputError
from icr_opt.mesh import mesh_link


def _octahedron():
    V = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float)
    F = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    return V, F


def _subdivided(V, F, times):
    """Each triangle split in four (midpoints shared), projected on the unit sphere: a closed mesh with more vertices."""
    for _ in range(times):
        mid: dict = {}
        verts = [tuple(v) for v in V]
        faces = []

        def m(a, b):
            k = (min(a, b), max(a, b))
            if k not in mid:
                p = (np.asarray(verts[a]) + np.asarray(verts[b])) / 2
                verts.append(tuple(p / np.linalg.norm(p)))
                mid[k] = len(verts) - 1
            return mid[k]

        for a, b, c in F:
            ab, bc, ca = m(a, b), m(b, c), m(c, a)
            faces += [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]
        V, F = np.array(verts), np.array(faces)
    return V, F


@pytest.mark.parametrize("times", [0, 1, 3])
def test_neighbours_are_the_vertices_sharing_an_edge_sorted(times):
    V, F = _subdivided(*_octahedron(), times)
    L = mesh_link(V, F)
    expect = [set() for _ in range(len(V))]
    for face in F:
        for a, b in ((0, 1), (1, 2), (2, 0)):
            expect[face[a]].add(int(face[b]))
            expect[face[b]].add(int(face[a]))
    for j in range(len(V)):
        assert L.indices[L.indptr[j]:L.indptr[j + 1]].tolist() == sorted(expect[j])
    # the normals point inward on this sphere: against the position
    assert np.all(np.einsum("ij,ij->i", L.normals, V) < 0)


def test_a_missing_face_names_the_first_edge_without_a_reverse():
    V, F = _subdivided(*_octahedron(), 1)
    G = np.delete(F, 5, axis=0)
    directed = [(int(f[a]), int(f[b])) for f in G for a, b in ((0, 1), (1, 2), (2, 0))]
    have = set(directed)
    # mesh_link lists the directed edges corner pair by corner pair: (0,1) of every face, then (1,2), then (2,0)
    order = [(int(f[0]), int(f[1])) for f in G] + [(int(f[1]), int(f[2])) for f in G] + [(int(f[2]), int(f[0])) for f in G]
    first = next(e for e in order if (e[1], e[0]) not in have)
    with pytest.raises(InputError, match=rf"not watertight: edge \({first[0]}, {first[1]}\) borders only one face"):
        mesh_link(V, G)


def test_a_flipped_face_names_the_smallest_edge_traversed_twice():
    V, F = _subdivided(*_octahedron(), 1)
    G = F.copy()
    G[3] = G[3][::-1]
    counts: dict = {}
    for f in G:
        for a, b in ((0, 1), (1, 2), (2, 0)):
            counts[(int(f[a]), int(f[b]))] = counts.get((int(f[a]), int(f[b])), 0) + 1
    first = min(e for e, c in counts.items() if c > 1)
    with pytest.raises(InputError, match=rf"edge \({first[0]}, {first[1]}\) is traversed twice"):
        mesh_link(V, G)
