"""Validation and quality report of a tetrahedral mesh (numpy only).

validate_tets() is the gate every tetrahedral wall passes through: it renumbers negatively
oriented elements, then rejects what no renumbering can fix (no elements, zero volume, folded
elements that overlap a neighbour, faces shared by three elements) with an InputError naming the
file and the problem.
"""

from dataclasses import asdict, dataclass, field

import numpy as np

from tetwear.model import tet_kernels as tk
from tetwear.errors import InputError

# An element whose volume is at most this fraction of the mean element volume is degenerate:
# far below what any mesher produces on purpose, far above rounding of a genuine zero (~1e-16).
DEGENERATE_VOLUME_FRACTION = 1e-12


def _first(ids, limit=5):
    ids = [int(i) for i in ids[:limit]]
    return ", ".join(map(str, ids))


def validate_tets(nodes, tets, source):
    """Check a tetrahedral mesh and orient it; returns (tets (M, 4) int64 all positive, n_flipped).

    nodes (N, 3) float64 m, tets (M, 4) integer node indices, source names the file in errors.
    Raises InputError for: bad shapes or indices, no tetrahedra, non-finite coordinates,
    degenerate (zero-volume) elements, inverted (folded) elements, non-manifold faces.
    """
    nodes = np.asarray(nodes, dtype=np.float64)
    tets = np.asarray(tets)
    if nodes.ndim != 2 or nodes.shape[1] != 3:
        raise InputError(source, f"nodes have shape {nodes.shape}", "an (N, 3) array of coordinates")
    if tets.size == 0:
        raise InputError(source, "the mesh has no tetrahedra",
                         "a 3D mesh: the .geo must define a Volume (Box, Extrude of a surface, ...)")
    if tets.ndim != 2 or tets.shape[1] != 4:
        raise InputError(source, f"tetrahedra have shape {tets.shape}", "an (M, 4) array of node indices")
    if not np.issubdtype(tets.dtype, np.integer):
        raise InputError(source, f"tetrahedra have dtype {tets.dtype}", "integer node indices")
    tets = tets.astype(np.int64)
    if tets.min() < 0 or tets.max() >= nodes.shape[0]:
        raise InputError(source, f"node indices span [{tets.min()}, {tets.max()}]",
                         f"indices in [0, {nodes.shape[0] - 1}] (nodes numbered from 0)")
    if not np.all(np.isfinite(nodes)):
        raise InputError(source, "some node coordinates are not finite", "finite coordinates in metres")

    vol = tk.signed_volumes(nodes, tets)
    mean_abs = float(np.mean(np.abs(vol)))
    degenerate = np.flatnonzero(np.abs(vol) <= DEGENERATE_VOLUME_FRACTION * mean_abs)
    if degenerate.size:
        raise InputError(
            source,
            f"{degenerate.size} degenerate (zero-volume) tetrahedra, e.g. element(s) {_first(degenerate)} "
            f"with volume {abs(vol[degenerate[0]]):.3e} m^3 against a mean of {mean_abs:.3e} m^3",
            "elements with four non-coplanar nodes: remesh (another --size, or remove duplicate points)")

    tets, flipped = tk.orient_positive(nodes, tets)
    table = tk.FaceTable(tets, nodes.shape[0])

    over = table.overshared_faces()
    if over.size:
        raise InputError(
            source,
            f"{over.size} faces are shared by three or more tetrahedra, e.g. a face of element "
            f"{int(over[0] // 4)}",
            "a conforming mesh in which every face belongs to one or two elements")

    # Across an interior face the two elements lie on opposite sides, so in a consistently
    # oriented mesh the face appears once with each winding. The same winding twice means one
    # element is folded over onto its neighbour: an inverted element that renumbering cannot fix.
    pairs = table.interior_pairs()
    parity = tk.winding_parity(table.faces)
    folded = pairs[parity[pairs[:, 0]] == parity[pairs[:, 1]]]
    if folded.size:
        involved = np.unique(folded // 4)
        # The inverted ones are those numbered against the mesh's majority orientation; their
        # neighbours across the folded faces are the elements they overlap.
        majority_negative = np.count_nonzero(flipped) * 2 > flipped.size
        inverted = involved[flipped[involved] != majority_negative]
        if inverted.size == 0:
            inverted = involved
        raise InputError(
            source,
            f"{inverted.size} inverted tetrahedra (e.g. element(s) {_first(inverted)}) fold over "
            f"their neighbours across {folded.shape[0]} shared face(s)",
            "a mesh without folded elements: remesh the geometry, or fix the nodes that were moved")
    return tets, int(np.count_nonzero(flipped))


@dataclass
class QualityReport:
    """What `tetwear mesh` prints. Lengths in m, volumes in m^3, angles in degrees."""

    source: str
    nodes: int
    tetrahedra: int
    exposed_faces: int
    volume_m3: float
    min_element_volume_m3: float
    mean_element_volume_m3: float
    min_dihedral_deg: float
    mean_dihedral_deg: float
    max_dihedral_deg: float
    shortest_edge_m: float
    mean_edge_m: float
    longest_edge_m: float
    components: int
    boundary_closed: bool
    flipped_elements: int = 0
    size_m: float | None = None
    mesh_time_s: float | None = None
    surface_groups: dict = field(default_factory=dict)  # name -> number of triangles
    volume_groups: dict = field(default_factory=dict)   # name -> number of tetrahedra

    def to_dict(self):
        return asdict(self)


def quality_report(nodes, tets, source, **extra):
    """QualityReport of positive tetrahedra (run validate_tets first). extra fills the optional fields."""
    vol = tk.signed_volumes(nodes, tets)
    ang = np.degrees(tk.dihedral_angles(nodes, tets))
    edges = tk.edge_lengths(nodes, tets)
    table = tk.FaceTable(tets, nodes.shape[0])
    brows = table.boundary_rows()
    bfaces = table.faces[brows]
    pairs = table.interior_pairs() // 4
    comps = tk.connected_components(tets.shape[0], pairs)
    return QualityReport(
        source=str(source),
        nodes=int(np.unique(tets).size),
        tetrahedra=int(tets.shape[0]),
        exposed_faces=int(brows.size),
        volume_m3=float(vol.sum()),
        min_element_volume_m3=float(vol.min()),
        mean_element_volume_m3=float(vol.mean()),
        min_dihedral_deg=float(ang.min()),
        mean_dihedral_deg=float(ang.mean()),
        max_dihedral_deg=float(ang.max()),
        shortest_edge_m=float(edges.min()),
        mean_edge_m=float(edges.mean()),
        longest_edge_m=float(edges.max()),
        components=int(comps.max()) + 1,
        boundary_closed=bool(tk.open_edges(bfaces).shape[0] == 0),
        **extra,
    )


def format_report(report):
    """The report as an aligned two-column text table."""
    r = report
    rows = [
        ("source", r.source),
        ("element size", "file default" if r.size_m is None else f"{r.size_m:g} m"),
        ("nodes", f"{r.nodes}"),
        ("tetrahedra", f"{r.tetrahedra}"),
        ("exposed faces", f"{r.exposed_faces}"),
        ("total volume", f"{r.volume_m3:.9g} m^3"),
        ("element volume min / mean", f"{r.min_element_volume_m3:.3e} / {r.mean_element_volume_m3:.3e} m^3"),
        ("dihedral angle min / mean / max",
         f"{r.min_dihedral_deg:.2f} / {r.mean_dihedral_deg:.2f} / {r.max_dihedral_deg:.2f} deg"),
        ("edge shortest / mean / longest",
         f"{r.shortest_edge_m:.4g} / {r.mean_edge_m:.4g} / {r.longest_edge_m:.4g} m"),
        ("connected parts", f"{r.components}"),
        ("boundary closed", "yes" if r.boundary_closed else "NO (open or non-manifold edges)"),
        ("renumbered to positive", f"{r.flipped_elements}"),
    ]
    for name, n in sorted(r.surface_groups.items()):
        rows.append((f"surface group '{name}'", f"{n} triangles"))
    for name, n in sorted(r.volume_groups.items()):
        rows.append((f"volume group '{name}'", f"{n} tetrahedra"))
    if r.mesh_time_s is not None:
        rows.append(("meshing time", f"{r.mesh_time_s:.2f} s"))
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)
