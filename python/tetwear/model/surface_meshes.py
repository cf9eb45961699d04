"""Structured triangle surface meshes for the surface-wear baseline wall, and the exposed
surface of a tetrahedral mesh, all as plain arrays.

Every function returns vertices (V, 3) float64 in m and triangles (T, 3) int64 wound
counter-clockwise seen from outside, so cross(b - a, c - a) points out of the material.

The grizzly bar follows the thesis's construction (chapter 6 and appendix D.4, createFourPointMesh
and addToMesh): each flat side is a structured grid of quads between four corner points, every
quad split into two triangles with the diagonal alternating in a zigzag (one diagonal where both
grid indices are odd or both even, the other elsewhere), and coincident vertices of neighbouring
sides are shared. Here the sharing is built in by indexing instead of merged afterwards.
"""

from typing import NamedTuple

import numpy as np

from tetwear.model import tet_kernels as tk

# The thesis screen's bar (docs/validation.md), in m.
BAR_LENGTH_M = 0.75
BAR_HEIGHT_M = 0.012
BAR_WIDTH_BACK_M = 0.04
BAR_WIDTH_FRONT_M = 0.02


class Surface(NamedTuple):
    vertices: np.ndarray   # (V, 3) float64, m
    triangles: np.ndarray  # (T, 3) int64, outward winding


class TetSurface(NamedTuple):
    vertices: np.ndarray   # (V, 3) float64, m: the mesh nodes on the exposed surface
    triangles: np.ndarray  # (T, 3) int64 into vertices, outward winding
    node_ids: np.ndarray   # (V,) int64: vertices[k] is TetMesh.nodes[node_ids[k]]
    owner: np.ndarray      # (T,) int64: the tetrahedron whose face triangle t is


def _zigzag_quads(p00, p10, p11, p01, i, j):
    """Two triangles per quad (p00, p10, p11, p01 counter-clockwise seen from outside).

    All arguments are equal-shaped int arrays; (i, j) are the quad's grid indices within its face.
    Where i and j have equal parity the diagonal runs p00-p11, elsewhere p10-p01 (thesis D.3).
    """
    same = (i % 2) == (j % 2)
    t1 = np.where(same[:, None], np.stack([p00, p10, p11], 1), np.stack([p00, p10, p01], 1))
    t2 = np.where(same[:, None], np.stack([p00, p11, p01], 1), np.stack([p10, p11, p01], 1))
    return np.concatenate([t1, t2])


def _check_counts(**counts):
    for name, n in counts.items():
        if int(n) != n or n < 1:
            raise ValueError(f"{name} = {n!r}: expected a whole number of segments >= 1")


def grizzly_bar_surface(n_long=180, n_across=5, n_up=3, *, length_m=BAR_LENGTH_M,
                        height_m=BAR_HEIGHT_M, width_back_m=BAR_WIDTH_BACK_M,
                        width_front_m=BAR_WIDTH_FRONT_M, ends=True, bottom=False):
    """Structured surface of one tapered grizzly bar, in the body frame of meshes/grizzly_bar.geo.

    Frame: x from the back end (0) to the front tip (length_m), y across (the bar spans
    |y| <= w(x)/2 with w linear from width_back_m to width_front_m), z up from the bottom (0) to
    the top (height_m).
    Segments: n_long along the bar, n_across over the top (and the end faces' width), n_up up each
    side (and the end faces' height); the thesis uses 180 x 5 x 3.
    ends: include the two end faces (n_across x n_up grids). bottom: include the bottom face
    (n_long x n_across); the thesis leaves it open since particles load the top and sides.
    Triangles: 2 n_long (2 n_up + n_across) on the top and sides, + 4 n_across n_up with ends,
    + 2 n_long n_across with the bottom.
    """
    _check_counts(n_long=n_long, n_across=n_across, n_up=n_up)
    nl, na, nu = int(n_long), int(n_across), int(n_up)
    k_top0, k_top1 = nu, nu + na            # ring indices where the top starts and ends
    k_end = 2 * nu + na                     # last ring index of the open ring (bottom of +y side)
    ring = k_end + na if bottom else k_end + 1   # vertices per station (closed ring wraps around)

    # Cross-section ring, walked so that (x along the bar) x (ring direction) points outward:
    # up the -y side, across the top towards +y, down the +y side, (back along the bottom).
    k = np.arange(ring)
    frac_y = np.select([k <= k_top0, k <= k_top1, k <= k_end],
                       [np.zeros(ring), (k - k_top0) / na, np.ones(ring)],
                       1.0 - (k - k_end) / na)                        # in [0, 1]: -y .. +y
    frac_z = np.select([k <= k_top0, k <= k_top1, k <= k_end],
                       [k / nu, np.ones(ring), (k_end - k) / nu], np.zeros(ring))
    i = np.arange(nl + 1)
    x = length_m * i / nl
    half = 0.5 * (width_back_m + (width_front_m - width_back_m) * i / nl)
    verts = np.empty((nl + 1, ring, 3))
    verts[:, :, 0] = x[:, None]
    verts[:, :, 1] = half[:, None] * (2.0 * frac_y[None, :] - 1.0)
    verts[:, :, 2] = height_m * frac_z[None, :]
    verts = verts.reshape(-1, 3)

    def vid(ii, kk):
        return ii * ring + kk % ring

    # Long faces: one grid over stations x ring segments; zigzag parity restarts on each face.
    n_seg = k_end + (na if bottom else 0)
    ii, kk = np.meshgrid(np.arange(nl), np.arange(n_seg), indexing="ij")
    ii, kk = ii.ravel(), kk.ravel()
    j_local = np.select([kk < k_top0, kk < k_top1, kk < k_end], [kk, kk - k_top0, kk - k_top1], kk - k_end)
    tris = [_zigzag_quads(vid(ii, kk), vid(ii + 1, kk), vid(ii + 1, kk + 1), vid(ii, kk + 1), ii, j_local)]

    if ends:
        extra = []  # end-face vertices that are not on the ring

        def cap(i_station, outward_plus_x):
            # Cap grid (a across, b up): boundary vertices come from the ring, the rest are new.
            a, b = np.meshgrid(np.arange(na + 1), np.arange(nu + 1), indexing="ij")
            idx = np.full(a.shape, -1, dtype=np.int64)
            idx[0, :] = vid(i_station, np.arange(nu + 1))                 # -y side, z up
            idx[na, :] = vid(i_station, k_end - np.arange(nu + 1))        # +y side, z up
            idx[:, nu] = vid(i_station, k_top0 + np.arange(na + 1))       # top edge, -y .. +y
            if bottom:
                idx[1:na, 0] = vid(i_station, k_end + na - np.arange(1, na))  # bottom edge
            new = idx < 0
            base = verts.shape[0] + sum(e.shape[0] for e in extra)
            idx[new] = base + np.arange(np.count_nonzero(new))
            h = half[i_station]
            pts = np.stack([np.full(a.shape, x[i_station]), h * (2.0 * a / na - 1.0), height_m * b / nu], -1)
            extra.append(pts[new])
            qa, qb = np.meshgrid(np.arange(na), np.arange(nu), indexing="ij")
            qa, qb = qa.ravel(), qb.ravel()
            p00, p10, p11, p01 = idx[qa, qb], idx[qa + 1, qb], idx[qa + 1, qb + 1], idx[qa, qb + 1]
            # (+y) x (+z) = +x: counter-clockwise for the front cap, reversed for the back cap.
            if outward_plus_x:
                return _zigzag_quads(p00, p10, p11, p01, qa, qb)
            return _zigzag_quads(p00, p01, p11, p10, qb, qa)

        tris.append(cap(0, False))
        tris.append(cap(nl, True))
        verts = np.concatenate([verts] + extra)
    return Surface(np.ascontiguousarray(verts), np.concatenate(tris).astype(np.int64))


def plate_surface(n_x=20, n_y=20, *, length_x_m=0.2, length_y_m=0.2, top_z_m=0.02, centre_xy=(0.0, 0.0)):
    """Structured triangle grid of a plate's top face (outward normal +z), zigzag diagonals.

    Defaults match meshes/plate.geo (0.2 m square, top at z = 0.02 m, 10 mm spacing); pass
    length 0.1, top 0.004 for meshes/thin_plate.geo. Triangles: 2 n_x n_y.
    """
    _check_counts(n_x=n_x, n_y=n_y)
    nx, ny = int(n_x), int(n_y)
    gx, gy = np.meshgrid(np.arange(nx + 1), np.arange(ny + 1), indexing="ij")
    verts = np.stack([centre_xy[0] + length_x_m * (gx / nx - 0.5),
                      centre_xy[1] + length_y_m * (gy / ny - 0.5),
                      np.full(gx.shape, float(top_z_m))], -1).reshape(-1, 3)
    qi, qj = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    qi, qj = qi.ravel(), qj.ravel()

    def vid(a, b):
        return a * (ny + 1) + b

    # (+x) x (+y) = +z: the quad (i,j), (i+1,j), (i+1,j+1), (i,j+1) is counter-clockwise from above.
    tris = _zigzag_quads(vid(qi, qj), vid(qi + 1, qj), vid(qi + 1, qj + 1), vid(qi, qj + 1), qi, qj)
    return Surface(verts, tris.astype(np.int64))


def tet_boundary_surface(mesh):
    """The exposed surface of a TetMesh (or anything with .nodes and .tets), outward wound.

    Only the nodes on the surface are kept (node_ids maps them back); owner names the element
    behind each triangle, so a surface wall can start from the same geometry as the tet wall.
    """
    faces, owner, _ = tk.boundary_faces(mesh.tets, mesh.nodes.shape[0])
    node_ids, compact = np.unique(faces, return_inverse=True)
    return TetSurface(np.ascontiguousarray(mesh.nodes[node_ids]), compact.reshape(-1, 3).astype(np.int64),
                      node_ids.astype(np.int64), owner.astype(np.int64))
