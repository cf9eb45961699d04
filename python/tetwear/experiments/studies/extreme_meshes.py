"""Small tetrahedral meshes built by hand for the extremes study (no gmsh meshing): boxes of cubes
split into six Kuhn tetrahedra, and the same box with one node moved so that an element on the
worn face becomes a sliver (minimum dihedral angle below 1 degree).

Arrays as in tetwear.model.tet_kernels: nodes (N, 3) float64 m, tets (M, 4) int64, faces (F, 3) int64.
"""
from __future__ import annotations

from itertools import permutations
from pathlib import Path

import numpy as np

from tetwear.model import tet_kernels as tk


def box_tets(nx: int, ny: int, nz: int, h, origin=(0.0, 0.0, 0.0)):
    """(nodes, tets) of nx x ny x nz cells of edge h (one number, or one per axis) from `origin`.
    Each cell is split into the six tetrahedra along its 000-111 diagonal (Kuhn/Freudenthal), which
    conform across cells; every tet is returned positively oriented."""
    o = np.asarray(origin, float)
    edge = np.broadcast_to(np.asarray(h, float), (3,))
    k, j, i = np.meshgrid(np.arange(nz + 1), np.arange(ny + 1), np.arange(nx + 1), indexing="ij")
    nodes = o + edge * np.column_stack([i.ravel(), j.ravel(), k.ravel()]).astype(float)

    def node(c):
        return c[..., 0] + (nx + 1) * (c[..., 1] + (ny + 1) * c[..., 2])

    ck, cj, ci = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    corner = np.column_stack([ci.ravel(), cj.ravel(), ck.ravel()])
    tets = []
    for p in permutations(range(3)):
        c = corner.copy()
        t = [node(c)]
        for axis in p:          # walk the diagonal one axis at a time
            c = c.copy()
            c[:, axis] += 1
            t.append(node(c))
        tets.append(np.column_stack(t))
    tets = np.stack(tets, axis=1).reshape(-1, 4).astype(np.int64)
    tets, _ = tk.orient_positive(nodes, tets)
    return nodes, tets


def faces_on_plane(nodes, tets, axis: int, value: float, tol: float = 1e-9):
    """(F, 3) boundary faces (outward) whose three nodes lie on the plane x[axis] = value."""
    faces, _, _ = tk.boundary_faces(tets, nodes.shape[0])
    on = np.all(np.abs(nodes[faces][:, :, axis] - value) <= tol * max(1.0, abs(value)), axis=1)
    return faces[on]


def min_dihedral_deg(nodes, tets) -> float:
    return float(np.degrees(tk.dihedral_angles(nodes, tets).min()))


def with_sliver(nodes, tets, axis: int = 2, top: float | None = None, target_deg: float = 0.5):
    """A copy of `nodes` with one node of the face x[axis] = top (the one nearest the face's
    centre) pushed into the wall until one of its tetrahedra is within a hair of flat: its
    smallest dihedral angle is then below target_deg (< 1 deg) while every element stays positive.

    The volume of each tet around the node is linear in the node's displacement along a fixed
    direction, so the distance at which the first one would flatten is exact; the node stops at
    the fraction of it that gives the target angle. Returns (nodes, index of the sliver tet)."""
    nodes = np.array(nodes, float)
    top = nodes[:, axis].max() if top is None else top
    on_top = np.flatnonzero(np.abs(nodes[:, axis] - top) <= 1e-9 * max(1.0, abs(top)))
    mid = nodes[on_top].mean(axis=0)
    v = int(on_top[np.argmin(np.linalg.norm(nodes[on_top] - mid, axis=1))])
    around = np.flatnonzero((tets == v).any(axis=1))
    # Straight in, tilted a little so that a single tet flattens first (not a symmetric group).
    d = -np.eye(3)[axis] + 0.13 * np.eye(3)[(axis + 1) % 3] + 0.07 * np.eye(3)[(axis + 2) % 3]
    d /= np.linalg.norm(d)
    v0 = tk.signed_volumes(nodes, tets[around])
    probe = nodes.copy()
    probe[v] += d
    slope = tk.signed_volumes(probe, tets[around]) - v0      # volume change per metre along d
    shrinking = slope < 0
    if not shrinking.any():
        raise ValueError("no tetrahedron around the face's centre node flattens along the chosen direction")
    s_max = float(np.min(v0[shrinking] / -slope[shrinking]))
    t = int(around[shrinking][np.argmin(v0[shrinking] / -slope[shrinking])])
    lo, hi = 0.0, 1.0        # fraction of s_max: bisect to the target angle
    for _ in range(60):
        f = 0.5 * (lo + hi)
        trial = nodes.copy()
        trial[v] = nodes[v] + f * s_max * d
        if min_dihedral_deg(trial, tets[[t]]) < target_deg:
            hi = f
        else:
            lo = f
    trial = nodes.copy()
    trial[v] = nodes[v] + hi * s_max * d
    assert np.all(tk.signed_volumes(trial, tets) > 0)
    return trial, t


def write_mesh(path, nodes, tets, anchor_faces=None) -> Path:
    """Writes the mesh as a .msh (physical surface "anchor" if given) for a scene's tet wall."""
    from tetwear.model import meshing
    groups = {"anchor": anchor_faces} if anchor_faces is not None and len(anchor_faces) else None
    mesh = meshing.from_arrays(nodes, tets, source=str(path), surface_groups=groups)
    meshing.write_msh(mesh, path)
    return Path(path)


def element_size(nodes, tets) -> float:
    """Mean edge length, m (the knob 'element size' of the study)."""
    return float(tk.edge_lengths(nodes, tets).mean())


