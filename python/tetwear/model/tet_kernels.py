"""Geometry kernels on plain tetrahedral-mesh arrays (numpy, vectorised, no gmsh).

Shapes used throughout:
  nodes  (N, 3) float64   node coordinates, m
  tets   (M, 4) int64     node indices of each tetrahedron
  faces  (F, 3) int64     node indices of triangles

A tetrahedron (a, b, c, d) is positive when det[b-a, c-a, d-a] > 0. For a positive tetrahedron the
rows of LOCAL_FACES give its four faces wound counter-clockwise seen from outside (right-hand
normal points outward); face f is the one opposite local vertex f.
"""

import numpy as np

# Face f is opposite local vertex f; each is outward-wound for a positive tetrahedron.
LOCAL_FACES = np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]], dtype=np.int64)

# The six edges (i, j) of a tetrahedron, and for each the two faces (k, l) that meet along it:
# the faces opposite the two vertices that are not on the edge.
LOCAL_EDGES = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]], dtype=np.int64)
EDGE_FACES = np.array([[2, 3], [1, 3], [1, 2], [0, 3], [0, 2], [0, 1]], dtype=np.int64)


def signed_volumes(nodes, tets):
    """(M,) signed volumes, m^3: det[b-a, c-a, d-a] / 6."""
    p = nodes[tets]
    e1, e2, e3 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0], p[:, 3] - p[:, 0]
    return np.einsum("ij,ij->i", e1, np.cross(e2, e3)) / 6.0


def orient_positive(nodes, tets):
    """Return (tets with every negative element renumbered positive, (M,) bool mask of those flipped).

    Swapping two vertices changes the sign of the volume and not the element; zero-volume elements
    are left as they are (validation rejects them).
    """
    flipped = signed_volumes(nodes, tets) < 0.0
    out = tets.copy()
    out[flipped, 2], out[flipped, 3] = tets[flipped, 3], tets[flipped, 2]
    return out, flipped


def all_faces(tets):
    """(4M, 3) faces of every tetrahedron, row 4*t + f is face f of tetrahedron t (outward if positive)."""
    return tets[:, LOCAL_FACES].reshape(-1, 3)


# Below this node count a sorted triple packs exactly into one int64: (a*N + b)*N + c < N**3 < 2**63.
PACKED_KEY_MAX_NODES = 2_097_151


def face_keys(faces, n_nodes):
    """(F,) key per triangle, equal for two triangles with the same three nodes in any order.

    Keys are int64 (a*N + b)*N + c of the sorted triple while N <= PACKED_KEY_MAX_NODES, and
    24-byte void records of the sorted triple above that; both kinds sort, np.unique, searchsorted
    and compare with ==, and keys from separate calls with the same N match.
    """
    s = np.sort(np.asarray(faces, dtype=np.int64), axis=1)
    n = int(n_nodes)
    if n <= PACKED_KEY_MAX_NODES:
        return (s[:, 0] * n + s[:, 1]) * n + s[:, 2]
    return np.ascontiguousarray(s).view(np.dtype((np.void, 24))).reshape(-1)


def winding_parity(faces):
    """(F,) 0 or 1: the parity of the permutation that sorts each triangle's nodes.

    Two occurrences of one triangle have the same orientation exactly when their parities agree.
    """
    a, b, c = faces[:, 0], faces[:, 1], faces[:, 2]
    return ((a > b).astype(np.int8) + (a > c) + (b > c)) % 2


class FaceTable:
    """Which tetrahedra share each face: the matching every face-based query starts from.

    Attributes:
      keys     (4M,) face key of face f of tet t at row 4*t + f
      unique   (U,)  distinct face keys (sorted)
      inverse  (4M,) row -> index into unique
      counts   (U,)  how many tetrahedra hold each distinct face (1 boundary, 2 interior)
    """

    def __init__(self, tets, n_nodes):
        self.tets = tets
        self.faces = all_faces(tets)
        self.keys = face_keys(self.faces, n_nodes)
        self.unique, self.inverse, self.counts = np.unique(
            self.keys, return_inverse=True, return_counts=True)
        self.inverse = self.inverse.reshape(-1)

    def boundary_rows(self):
        """(F,) rows (4*t + f) of the faces that belong to exactly one tetrahedron."""
        return np.flatnonzero(self.counts[self.inverse] == 1)

    def interior_pairs(self):
        """(P, 2) rows of the two occurrences of each face shared by exactly two tetrahedra."""
        order = np.argsort(self.inverse, kind="stable")
        inv_sorted = self.inverse[order]
        shared = self.counts[inv_sorted] == 2
        rows = order[shared]
        # Sorted by face, each shared face's two rows are adjacent.
        return rows.reshape(-1, 2)

    def overshared_faces(self):
        """(K,) rows of one occurrence of each face held by three or more tetrahedra (non-manifold)."""
        bad = np.flatnonzero(self.counts > 2)
        if bad.size == 0:
            return np.empty(0, dtype=np.int64)
        first = np.full(self.unique.size, -1, dtype=np.int64)
        rows = np.arange(self.inverse.size, dtype=np.int64)
        first[self.inverse[::-1]] = rows[::-1]
        return first[bad]


def boundary_faces(tets, n_nodes=None):
    """Exposed faces of a mesh of positive tetrahedra.

    Returns (faces (F, 3) int64 wound outward, owner (F,) int64 tetrahedron, local (F,) face 0..3).
    """
    tets = np.asarray(tets, dtype=np.int64)
    n = int(tets.max()) + 1 if n_nodes is None else int(n_nodes)
    table = FaceTable(tets, n)
    rows = table.boundary_rows()
    return table.faces[rows], rows // 4, rows % 4


def face_adjacency(tets, n_nodes=None):
    """(M, 4) int64: the tetrahedron across face f of tet t, or -1 where the face is exposed.

    Faces held by three or more tetrahedra (non-manifold) are left at -1.
    """
    tets = np.asarray(tets, dtype=np.int64)
    n = int(tets.max()) + 1 if n_nodes is None else int(n_nodes)
    table = FaceTable(tets, n)
    pairs = table.interior_pairs()
    adj = np.full(tets.shape[0] * 4, -1, dtype=np.int64)
    adj[pairs[:, 0]] = pairs[:, 1] // 4
    adj[pairs[:, 1]] = pairs[:, 0] // 4
    return adj.reshape(-1, 4)


def connected_components(n_items, pairs):
    """(n_items,) int64 component label 0..C-1 of each item, items joined by the (P, 2) pairs.

    Min-label propagation with pointer jumping: each sweep halves the distance labels still
    have to travel, so it finishes in O(log diameter) sweeps for mesh-like graphs.
    """
    label = np.arange(n_items, dtype=np.int64)
    if n_items == 0:
        return label
    i, j = pairs[:, 0], pairs[:, 1]
    while True:
        lo = np.minimum(label[i], label[j])
        new = label.copy()
        np.minimum.at(new, label[i], lo)
        np.minimum.at(new, label[j], lo)
        np.minimum.at(new, i, lo)
        np.minimum.at(new, j, lo)
        while True:  # pointer jumping until every label is a root
            nxt = new[new]
            if np.array_equal(nxt, new):
                break
            new = nxt
        if np.array_equal(new, label):
            break
        label = new
    _, compact = np.unique(label, return_inverse=True)
    return compact.reshape(-1).astype(np.int64)


def outward_face_normals(nodes, tets):
    """(M, 4, 3) unit outward normals of the four faces of positive tetrahedra."""
    p = nodes[tets]  # (M, 4, 3)
    a = p[:, LOCAL_FACES[:, 0]]
    b = p[:, LOCAL_FACES[:, 1]]
    c = p[:, LOCAL_FACES[:, 2]]
    n = np.cross(b - a, c - a)
    return n / np.linalg.norm(n, axis=2, keepdims=True)


def dihedral_angles(nodes, tets):
    """(M, 6) interior dihedral angles, rad, at the edges LOCAL_EDGES of positive tetrahedra.

    The interior angle between two faces with outward unit normals n_k, n_l is pi - acos(n_k . n_l),
    i.e. acos(-n_k . n_l).
    """
    n = outward_face_normals(nodes, tets)
    dots = np.einsum("mei,mei->me", n[:, EDGE_FACES[:, 0]], n[:, EDGE_FACES[:, 1]])
    return np.arccos(np.clip(-dots, -1.0, 1.0))


def edge_lengths(nodes, tets):
    """(M, 6) lengths, m, of the edges LOCAL_EDGES of each tetrahedron."""
    p = nodes[tets]
    return np.linalg.norm(p[:, LOCAL_EDGES[:, 1]] - p[:, LOCAL_EDGES[:, 0]], axis=2)


def surface_enclosed_volume(nodes, faces):
    """Volume, m^3, enclosed by a closed outward-wound triangle surface (divergence theorem).

    V = sum over triangles of a . (b x c) / 6 (signed tetrahedra from the origin).
    """
    a, b, c = nodes[faces[:, 0]], nodes[faces[:, 1]], nodes[faces[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def triangle_areas(nodes, faces):
    """(F,) areas, m^2, of triangles."""
    a, b, c = nodes[faces[:, 0]], nodes[faces[:, 1]], nodes[faces[:, 2]]
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)


def open_edges(faces):
    """Directed edges (E, 2) of a triangle surface that lack their reverse twin exactly once.

    A closed, consistently oriented, manifold surface has every directed edge (u, v) exactly once
    and its reverse (v, u) exactly once; this returns the directed edges that break that rule
    (open borders, flipped neighbours, edges used three or more times). Empty means closed.
    """
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    n = int(faces.max()) + 1 if faces.size else 0
    fwd = e[:, 0] * n + e[:, 1]
    rev = e[:, 1] * n + e[:, 0]
    uniq, counts = np.unique(fwd, return_counts=True)
    dup = counts[np.searchsorted(uniq, fwd)] > 1
    pos = np.minimum(np.searchsorted(uniq, rev), uniq.size - 1)
    has_twin = uniq[pos] == rev
    return e[dup | ~has_twin]
