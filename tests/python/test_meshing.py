"""Meshing: gmsh .geo -> validated TetMesh, quality report, .msh I/O, structured surfaces.

Tolerances: the shipped geometries are polyhedra, so a tetrahedral mesh of one fills it exactly and
its volume equals the analytic volume up to floating-point rounding of a sum of ~1e3-1e4 element
volumes (~1e-13 relative); 1e-9 leaves room for that and still catches a missing element (>1e-4).
"""

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tetwear.model import meshing
from tetwear.model import tet_kernels as tk
from tetwear.cli.commands import COMMAND_MODULES, mesh_cmd
from tetwear.errors import InputError
from tetwear.model.mesh_quality import quality_report, validate_tets
from tetwear.model.surface_meshes import grizzly_bar_surface, plate_surface, tet_boundary_surface

ROOT = Path(__file__).resolve().parents[2]
MESHES = ROOT / "meshes"
REL = 1e-9  # see the module docstring

# name -> (file, coarse test size m, analytic volume m^3)
SHIPPED = {
    "plate": (MESHES / "plate.geo", 0.02, 0.2 * 0.2 * 0.02),
    "thin_plate": (MESHES / "thin_plate.geo", 0.01, 0.1 * 0.1 * 0.004),
    "grizzly_bar": (MESHES / "grizzly_bar.geo", 0.012, 0.75 * 0.012 * (0.04 + 0.02) / 2),
    "screen_grizzly_bar": (MESHES / "screen" / "grizzly_bar.geo", 0.012, 0.75 * 0.012 * (0.04 + 0.02) / 2),
}


@pytest.fixture(scope="module")
def coarse():
    return {name: meshing.mesh_geo(path, size) for name, (path, size, _) in SHIPPED.items()}


def _face_normals(nodes, faces):
    a, b, c = nodes[faces[:, 0]], nodes[faces[:, 1]], nodes[faces[:, 2]]
    n = np.cross(b - a, c - a)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


# ---------------------------------------------------------------- shipped geometries

@pytest.mark.parametrize("name", list(SHIPPED))
def test_shipped_geo_meshes_to_a_closed_positive_mesh_of_the_exact_volume(coarse, name):
    mesh = coarse[name]
    _, size, volume = SHIPPED[name]
    assert mesh.nodes.dtype == np.float64 and mesh.nodes.shape[1] == 3
    assert mesh.tets.dtype == np.int64 and mesh.tets.shape[1] == 4
    # Contiguous numbering from 0 and every node used by some element.
    assert np.array_equal(np.unique(mesh.tets), np.arange(mesh.nodes.shape[0]))
    vol = mesh.volumes()
    assert np.all(vol > 0)
    assert vol.sum() == pytest.approx(volume, rel=REL)
    faces, owner, _ = mesh.boundary()
    assert tk.open_edges(faces).shape == (0, 2), "exposed surface must be closed and consistently wound"
    # Divergence theorem: the outward boundary encloses exactly the sum of element volumes.
    centred = mesh.nodes - mesh.nodes.mean(axis=0)
    assert tk.surface_enclosed_volume(centred, faces) == pytest.approx(vol.sum(), rel=REL)
    # Every boundary face belongs to its owner element (checked on a sample, it is a Python loop).
    assert all(np.isin(faces[k], mesh.tets[owner[k]]).all() for k in range(0, faces.shape[0], 97))
    r = mesh.report()
    assert r.components == 1 and r.boundary_closed and r.tetrahedra == mesh.tets.shape[0]
    assert r.exposed_faces == faces.shape[0]
    assert 0.3 * size < r.mean_edge_m < 1.5 * size, "--size sets the element size"
    assert r.min_dihedral_deg > 5.0, "shipped meshes are free of slivers (HXT, see the .geo files)"


def test_plate_anchor_is_the_whole_bottom_face_wound_outward(coarse):
    m = coarse["plate"]
    pts = m.nodes[m.anchor_faces]
    assert np.all(pts[:, :, 2] == 0.0)
    assert tk.triangle_areas(m.nodes, m.anchor_faces).sum() == pytest.approx(0.2 * 0.2, rel=REL)
    assert np.allclose(_face_normals(m.nodes, m.anchor_faces), [0, 0, -1], atol=1e-12)
    assert m.nowear_faces.shape == (0, 3)


def test_thin_plate_anchor_and_nowear_are_the_four_rim_faces(coarse):
    m = coarse["thin_plate"]
    pts = m.nodes[m.anchor_faces].reshape(-1, 3)
    on_rim = np.isclose(np.abs(pts[:, 0]), 0.05, atol=1e-12) | np.isclose(np.abs(pts[:, 1]), 0.05, atol=1e-12)
    assert np.all(on_rim)
    assert tk.triangle_areas(m.nodes, m.anchor_faces).sum() == pytest.approx(4 * 0.1 * 0.004, rel=REL)
    n = _face_normals(m.nodes, m.anchor_faces)
    centroid = m.nodes[m.anchor_faces].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", n, centroid) > 0), "rim faces wound outward"
    assert np.array_equal(np.sort(np.sort(m.nowear_faces, 1), 0), np.sort(np.sort(m.anchor_faces, 1), 0))


def test_grizzly_bar_anchor_is_the_root_face_and_the_frame_is_documented(coarse):
    m = coarse["grizzly_bar"]
    lo, hi = m.nodes.min(axis=0), m.nodes.max(axis=0)
    assert lo == pytest.approx([0.0, -0.02, 0.0], abs=1e-12)
    assert hi == pytest.approx([0.75, 0.02, 0.012], abs=1e-12)
    # The tip is 20 mm wide: nodes at x = 0.75 span |y| <= 0.01.
    tip = m.nodes[np.isclose(m.nodes[:, 0], 0.75, atol=1e-12)]
    assert np.abs(tip[:, 1]).max() == pytest.approx(0.01, abs=1e-12)
    assert np.all(m.nodes[m.anchor_faces][:, :, 0] == 0.0)
    assert tk.triangle_areas(m.nodes, m.anchor_faces).sum() == pytest.approx(0.04 * 0.012, rel=REL)
    assert np.allclose(_face_normals(m.nodes, m.anchor_faces), [-1, 0, 0], atol=1e-12)


def test_screen_bar_is_the_same_mesh_as_the_reference_bar(coarse):
    a, b = coarse["grizzly_bar"], coarse["screen_grizzly_bar"]
    assert np.array_equal(a.nodes, b.nodes) and np.array_equal(a.tets, b.tets)
    assert np.array_equal(a.anchor_faces, b.anchor_faces)


def test_thin_plate_default_size_is_one_to_a_few_elements_thick():
    m = meshing.mesh_geo(SHIPPED["thin_plate"][0])
    r = m.report()
    # Mean edge between a third of and twice the 4 mm thickness: one to three elements through it.
    assert 0.004 / 3 < r.mean_edge_m < 2 * 0.004
    assert r.min_dihedral_deg > 5.0


def test_size_and_size_factor_change_the_element_count():
    path = SHIPPED["plate"][0]
    coarse_mesh = meshing.mesh_geo(path, 0.04)
    fine = meshing.mesh_geo(path, 0.02)
    assert fine.tets.shape[0] > 2 * coarse_mesh.tets.shape[0]
    scaled = meshing.mesh_geo(path, size_factor=2.0)  # file lc 0.01 -> 0.02
    default = meshing.mesh_geo(path)
    assert scaled.tets.shape[0] < default.tets.shape[0] / 2
    assert scaled.size is None and fine.size == 0.02


def test_a_callers_gmsh_session_is_left_as_it_was():
    import gmsh

    gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("user")
        gmsh.option.setNumber("Mesh.MeshSizeMax", 0.123)
        models = gmsh.model.list()
        m = meshing.mesh_geo(SHIPPED["plate"][0], 0.04)
        assert m.tets.shape[0] > 0
        assert gmsh.isInitialized() and gmsh.model.getCurrent() == "user"
        assert gmsh.option.getNumber("Mesh.MeshSizeMax") == 0.123
        assert gmsh.model.list() == models, "the meshing model was removed"
    finally:
        gmsh.finalize()


def test_meshing_is_deterministic():
    path, size, _ = SHIPPED["grizzly_bar"]
    a, b = meshing.mesh_geo(path, size), meshing.mesh_geo(path, size)
    assert np.array_equal(a.nodes, b.nodes) and np.array_equal(a.tets, b.tets)


# ---------------------------------------------------------------- .msh I/O

def test_write_then_load_msh_round_trips_bit_exactly(coarse, tmp_path):
    m = coarse["thin_plate"]
    out = tmp_path / "thin.msh"
    meshing.write_msh(m, out)
    assert [p.name for p in tmp_path.iterdir()] == ["thin.msh"], "no temporary file left behind"
    back = meshing.load_msh(out)
    assert np.array_equal(back.nodes, m.nodes) and np.array_equal(back.tets, m.tets)
    assert set(back.surface_groups) == {"anchor", "nowear"}
    assert np.array_equal(back.anchor_faces, m.anchor_faces)
    assert np.array_equal(back.nowear_faces, m.nowear_faces)
    assert set(back.volume_groups) == {"plate"}
    assert np.array_equal(back.volume_groups["plate"], np.arange(m.tets.shape[0]))
    # load_mesh dispatches on the suffix.
    assert np.array_equal(meshing.load_mesh(out).tets, m.tets)


def test_write_msh_replaces_an_existing_file_whole_and_checks_the_target(coarse, tmp_path):
    out = tmp_path / "m.msh"
    out.write_text("stale")
    meshing.write_msh(coarse["plate"], out)
    assert meshing.load_msh(out).tets.shape == coarse["plate"].tets.shape
    with pytest.raises(InputError, match="output folder does not exist"):
        meshing.write_msh(coarse["plate"], tmp_path / "missing" / "m.msh")
    with pytest.raises(InputError, match="ending in .msh"):
        meshing.write_msh(coarse["plate"], tmp_path / "m.vtu")


def test_msh_without_groups_and_with_several_volume_groups(tmp_path):
    nodes, tets = _cube_with_centre()
    groups = {"left": np.arange(0, 6), "right": np.arange(6, 12), "all": np.arange(12)}
    m = meshing.from_arrays(nodes, tets, volume_groups=groups)
    meshing.write_msh(m, tmp_path / "c.msh")
    back = meshing.load_msh(tmp_path / "c.msh")
    assert back.surface_groups == {} and back.anchor_faces.shape == (0, 3)
    assert np.array_equal(back.nodes, m.nodes)
    assert {k: v.tolist() for k, v in back.volume_groups.items()} == {k: v.tolist() for k, v in groups.items()}


# ---------------------------------------------------------------- errors

def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_broken_geo_is_rejected_naming_the_file_and_line(tmp_path):
    p = _write(tmp_path, "broken.geo", 'SetFactory("OpenCASCADE");\nBox(1) = {0,0,0, 1,1 ;\n')
    with pytest.raises(InputError) as err:
        meshing.mesh_geo(p)
    msg = str(err.value)
    assert msg.startswith(f"{p}: gmsh cannot read it") and "line 2" in msg and "expected" in msg
    assert "\n" not in msg


def test_surface_only_geo_has_no_tetrahedra(tmp_path):
    p = _write(tmp_path, "flat.geo", 'SetFactory("OpenCASCADE");\nRectangle(1) = {0,0,0, 1,1};\n')
    with pytest.raises(InputError, match="no tetrahedra") as err:
        meshing.mesh_geo(p)
    assert str(err.value).startswith(str(p))


def test_volume_gmsh_cannot_fill_is_rejected(tmp_path):
    # A cube whose surface loop misses its sixth face: gmsh only warns and leaves it empty.
    text = """
Point(1) = {0,0,0,0.5}; Point(2) = {1,0,0,0.5}; Point(3) = {1,1,0,0.5}; Point(4) = {0,1,0,0.5};
Point(5) = {0,0,1,0.5}; Point(6) = {1,0,1,0.5}; Point(7) = {1,1,1,0.5}; Point(8) = {0,1,1,0.5};
Line(1) = {1,2}; Line(2) = {2,3}; Line(3) = {3,4}; Line(4) = {4,1};
Line(5) = {5,6}; Line(6) = {6,7}; Line(7) = {7,8}; Line(8) = {8,5};
Line(9) = {1,5}; Line(10) = {2,6}; Line(11) = {3,7}; Line(12) = {4,8};
Curve Loop(1) = {1,2,3,4}; Plane Surface(1) = {1};
Curve Loop(2) = {5,6,7,8}; Plane Surface(2) = {2};
Curve Loop(3) = {1,10,-5,-9}; Plane Surface(3) = {3};
Curve Loop(4) = {2,11,-6,-10}; Plane Surface(4) = {4};
Curve Loop(5) = {3,12,-7,-11}; Plane Surface(5) = {5};
Surface Loop(1) = {1,2,3,4,5};
Volume(1) = {1};
"""
    p = _write(tmp_path, "open.geo", text)
    with pytest.raises(InputError, match=r"gmsh cannot mesh volume\(s\) 1 of 1"):
        meshing.mesh_geo(p)


def test_msh_with_only_triangles_has_no_tetrahedra(tmp_path):
    import gmsh

    out = tmp_path / "flat.msh"
    gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.occ.addRectangle(0, 0, 0, 1, 1)
        gmsh.model.occ.synchronize()
        gmsh.model.mesh.generate(2)
        gmsh.write(str(out))
    finally:
        gmsh.finalize()
    with pytest.raises(InputError, match="flat.msh: the mesh has no tetrahedra"):
        meshing.load_msh(out)


def test_hexahedral_mesh_is_rejected(tmp_path):
    text = ('SetFactory("OpenCASCADE");\nRectangle(1) = {0,0,0, 1,1};\n'
            "Transfinite Curve{:} = 3; Transfinite Surface{1}; Recombine Surface{1};\n"
            "Extrude {0,0,1} { Surface{1}; Layers{2}; Recombine; }\n")
    p = _write(tmp_path, "hex.geo", text)
    with pytest.raises(InputError, match="non-tetrahedral volume elements .*hexahedron"):
        meshing.mesh_geo(p)


def test_bad_paths_and_sizes(tmp_path):
    with pytest.raises(InputError, match="file not found"):
        meshing.mesh_geo(tmp_path / "nope.geo")
    p = _write(tmp_path, "x.stl", "solid x\nendsolid x\n")
    with pytest.raises(InputError, match="unknown file type"):
        meshing.mesh_geo(p)
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(InputError, match="--size"):
            meshing.mesh_geo(SHIPPED["plate"][0], bad)
    with pytest.raises(InputError, match="not-a-mesh.msh: gmsh cannot read it"):
        meshing.load_msh(_write(tmp_path, "not-a-mesh.msh", "$MeshFormat\ngarbage\n"))


# ---------------------------------------------------------------- validation on arrays

def _cube_with_centre(centre=(0.5, 0.5, 0.5)):
    """Unit cube cut into 12 positive tetrahedra: each face's two triangles joined to a centre node."""
    corners = np.array([[i & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], dtype=np.float64)
    nodes = np.vstack([corners, centre])
    # Each cube face as a quad wound outward (corner index = x + 2y + 4z).
    quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    tets = []
    for a, b, c, d in quads:
        for tri in ((a, b, c), (a, c, d)):
            # Outward triangle + interior point is negative; swap two to make it positive.
            tets.append([tri[0], tri[2], tri[1], 8])
    return nodes, np.array(tets, dtype=np.int64)


def test_cube_with_centre_helper_is_a_valid_positive_mesh():
    nodes, tets = _cube_with_centre()
    assert np.all(tk.signed_volumes(nodes, tets) > 0)
    out, flipped = validate_tets(nodes, tets, "cube")
    assert flipped == 0 and np.array_equal(out, tets)
    assert tk.signed_volumes(nodes, tets).sum() == pytest.approx(1.0, rel=1e-15)


def test_negatively_numbered_elements_are_renumbered_not_rejected():
    nodes, tets = _cube_with_centre()
    tets[[1, 4, 7], 0], tets[[1, 4, 7], 1] = tets[[1, 4, 7], 1], tets[[1, 4, 7], 0]
    m = meshing.from_arrays(nodes, tets, source="renumbered")
    assert m.flipped == 3 and np.all(m.volumes() > 0)
    assert m.report().flipped_elements == 3


def test_inverted_element_is_rejected():
    # The centre pushed out through the top face: the two top elements fold over their neighbours.
    nodes, tets = _cube_with_centre(centre=(0.5, 0.5, 1.3))
    with pytest.raises(InputError, match=r"2 inverted tetrahedra \(e.g. element\(s\) 2, 3\)") as err:
        validate_tets(nodes, tets, "folded.msh")
    assert str(err.value).startswith("folded.msh: ")


def test_zero_volume_element_is_rejected():
    nodes, tets = _cube_with_centre(centre=(0.5, 0.5, 1.0))  # centre on the top face
    with pytest.raises(InputError, match="2 degenerate"):
        validate_tets(nodes, tets, "flat.msh")
    # A thin but genuine element (volume 2e-9 of the mean, above the 1e-12 threshold) is accepted.
    nodes, tets = _cube_with_centre(centre=(0.5, 0.5, 1.0 - 1e-9))
    out, _ = validate_tets(nodes, tets, "thin.msh")
    assert np.all(tk.signed_volumes(nodes, out) > 0)


def test_other_invalid_arrays():
    nodes, tets = _cube_with_centre()
    with pytest.raises(InputError, match="no tetrahedra"):
        validate_tets(nodes, np.empty((0, 4), dtype=np.int64), "empty")
    with pytest.raises(InputError, match="node indices"):
        validate_tets(nodes, tets + 1, "range")
    with pytest.raises(InputError, match="shape"):
        validate_tets(nodes, tets[:, :3], "shape")
    # A face shared by three elements.
    n3 = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, -1], [0.3, 0.3, 1]], float)
    t3 = np.array([[0, 1, 2, 3], [0, 2, 1, 4], [0, 1, 2, 5]])
    with pytest.raises(InputError, match="three or more"):
        validate_tets(n3, t3, "nonmanifold")
    bad = nodes.copy()
    bad[0, 0] = np.nan
    with pytest.raises(InputError, match="not finite"):
        validate_tets(bad, tets, "nan")


def test_group_faces_must_be_faces_of_the_mesh():
    nodes, tets = _cube_with_centre()
    with pytest.raises(InputError, match="'anchor' has 1 triangles that are no face"):
        meshing.from_arrays(nodes, tets, surface_groups={"anchor": [[0, 1, 7]]})
    # A boundary triangle given inward is rewound outward; z = 0 face's outward normal is -z.
    m = meshing.from_arrays(nodes, tets, surface_groups={"anchor": [[0, 1, 3], [0, 3, 2]]})
    assert np.allclose(_face_normals(m.nodes, m.anchor_faces), [0, 0, -1])


# ---------------------------------------------------------------- kernels on exact small cases

def test_dihedral_angles_and_edges_of_exact_tetrahedra():
    corner = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float64)
    t = np.array([[0, 1, 2, 3]])
    ang = np.sort(np.degrees(tk.dihedral_angles(corner, t))[0])
    # Right-corner tetrahedron: 90 deg at the three edges through the origin, acos(1/sqrt 3) elsewhere.
    expect = np.sort([90, 90, 90] + [np.degrees(np.arccos(1 / np.sqrt(3)))] * 3)
    assert ang == pytest.approx(expect, abs=1e-12)
    assert np.sort(tk.edge_lengths(corner, t)[0]) == pytest.approx([1, 1, 1] + [np.sqrt(2)] * 3, rel=1e-15)
    assert tk.signed_volumes(corner, t)[0] == pytest.approx(1 / 6, rel=1e-15)
    regular = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=np.float64)
    t = np.array([[0, 1, 2, 3]]) if tk.signed_volumes(regular, np.array([[0, 1, 2, 3]]))[0] > 0 \
        else np.array([[0, 2, 1, 3]])
    r = quality_report(regular, t, "regular")
    # Regular tetrahedron: every dihedral angle is acos(1/3) = 70.5288 deg.
    assert r.min_dihedral_deg == pytest.approx(np.degrees(np.arccos(1 / 3)), abs=1e-12)
    assert r.max_dihedral_deg == pytest.approx(r.min_dihedral_deg, abs=1e-12)
    assert r.shortest_edge_m == pytest.approx(2 * np.sqrt(2), rel=1e-15)
    assert r.volume_m3 == pytest.approx(8 / 3, rel=1e-15)  # edge a = 2 sqrt 2: a^3 / (6 sqrt 2)
    assert r.exposed_faces == 4 and r.boundary_closed and r.components == 1


def test_adjacency_components_and_open_edges():
    nodes, tets = _cube_with_centre()
    adj = tk.face_adjacency(tets)
    # The centre is local vertex 3, so face 3 (opposite it) is the cube face, the others interior.
    assert np.all(adj[:, 3] == -1) and np.all(adj[:, :3] >= 0)
    # Adjacency is symmetric: t's neighbour across some face has t as a neighbour.
    assert all(t in adj[n] for t in range(12) for n in adj[t, :3])
    two = np.vstack([nodes, nodes + [5, 0, 0]])
    both = np.vstack([tets, tets + 9])
    pairs = tk.FaceTable(both, two.shape[0]).interior_pairs() // 4
    labels = tk.connected_components(both.shape[0], pairs)
    assert np.array_equal(labels, np.repeat([0, 1], 12))
    faces, _, _ = tk.boundary_faces(tets)
    assert tk.open_edges(faces).shape[0] == 0
    assert tk.open_edges(faces[1:]).shape[0] == 3  # one missing triangle leaves a 3-edge hole
    flipped = faces.copy()
    flipped[0] = flipped[0, ::-1]
    assert tk.open_edges(flipped).shape[0] > 0


def test_face_matching_above_the_packed_key_limit(coarse, monkeypatch):
    # Meshes with more than ~2.1 million nodes match faces by byte records instead of packed
    # int64 keys; force that path on a small mesh and compare with the packed one.
    m = coarse["thin_plate"]
    packed = m.boundary()
    groups = {"anchor": m.anchor_faces[:, ::-1]}
    packed_groups = meshing.from_arrays(m.nodes, m.tets, surface_groups=groups).anchor_faces
    monkeypatch.setattr(tk, "PACKED_KEY_MAX_NODES", 0)
    records = m.boundary()
    assert all(np.array_equal(a, b) for a, b in zip(packed, records))
    assert np.array_equal(meshing.from_arrays(m.nodes, m.tets, surface_groups=groups).anchor_faces, packed_groups)
    assert np.array_equal(packed_groups, m.anchor_faces)  # rewound outward again


# ---------------------------------------------------------------- structured surfaces

BAR_VOLUME = 0.75 * 0.012 * 0.03


def _bar_areas():
    side = 0.012 * np.hypot(0.75, 0.01)  # each long side is a rectangle along the tapered edge
    return {"top": 0.75 * 0.03, "sides": 2 * side, "ends": 0.012 * (0.04 + 0.02), "bottom": 0.75 * 0.03}


def test_thesis_bar_surface_counts_area_volume_and_outward_normals():
    v, t = grizzly_bar_surface()  # 180 x 5 x 3, ends, open bottom
    assert t.shape == (2 * 180 * (2 * 3 + 5) + 4 * 5 * 3, 3)  # 3960 along the bar + 60 on the ends
    # Vertices: 181 stations x 12 ring points, plus per end the 4 x 2 interior and 4 bottom-edge points.
    assert v.shape == (181 * 12 + 2 * (4 * 2 + 4), 3)
    assert np.unique(v, axis=0).shape[0] == v.shape[0], "coincident vertices are shared"
    a = _bar_areas()
    assert tk.triangle_areas(v, t).sum() == pytest.approx(a["top"] + a["sides"] + a["ends"], rel=1e-12)
    # Open only along the bottom: every open edge lies in z = 0.
    oe = tk.open_edges(t)
    assert oe.shape[0] == 2 * 180 + 2 * 5 and np.all(v[oe][:, :, 2] == 0.0)
    # With the bottom open the divergence theorem still gives the volume when the origin is on
    # z = 0, since the missing face contributes x . n = -z = 0 there.
    assert tk.surface_enclosed_volume(v, t) == pytest.approx(BAR_VOLUME, rel=1e-12)
    # The bar is convex, so outward normals point away from an interior point.
    n = _face_normals(v, t)
    c = v[t].mean(axis=1) - [0.375, 0.0, 0.006]
    assert np.all(np.einsum("ij,ij->i", n, c) > 0)
    assert np.all(n[np.all(v[t][:, :, 2] == 0.012, axis=1)] @ [0, 0, 1] > 1 - 1e-12)


def test_bar_surface_closed_with_bottom_and_custom_resolution():
    v, t = grizzly_bar_surface(90, 4, 2, bottom=True)
    assert t.shape[0] == 2 * 90 * (2 * 2 + 4) + 4 * 4 * 2 + 2 * 90 * 4
    assert tk.open_edges(t).shape[0] == 0
    a = _bar_areas()
    assert tk.triangle_areas(v, t).sum() == pytest.approx(sum(a.values()), rel=1e-12)
    assert tk.surface_enclosed_volume(v - [0.3, 0.01, 0.02], t) == pytest.approx(BAR_VOLUME, rel=1e-12)
    v2, t2 = grizzly_bar_surface(10, 5, 3, ends=False)
    assert t2.shape[0] == 2 * 10 * 11
    with pytest.raises(ValueError, match="n_across"):
        grizzly_bar_surface(10, 0, 3)


def test_bar_surface_zigzag_alternates_the_diagonal():
    v, t = grizzly_bar_surface(4, 1, 1, ends=False)
    # Top face: quads (i, 0); the diagonal of quad i runs from (x_i, -y) to (x_{i+1}, +y) for even i.
    edges = {tuple(sorted(e)) for tri in t for e in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0]))}
    ring = 4  # points per station: (-y,0), (-y,H), (+y,H), (+y,0)
    for i in range(4):
        p00, p11 = i * ring + 1, (i + 1) * ring + 2      # (x_i,-y,H) - (x_i+1,+y,H)
        p10, p01 = (i + 1) * ring + 1, i * ring + 2
        expect_main = (i % 2) == (0 % 2)
        assert (tuple(sorted((p00, p11))) in edges) == expect_main
        assert (tuple(sorted((p10, p01))) in edges) != expect_main


def test_plate_surface_matches_the_plate_top_face():
    v, t = plate_surface()
    assert t.shape == (2 * 20 * 20, 3) and v.shape == (21 * 21, 3)
    assert np.all(v[:, 2] == 0.02)
    assert v[:, 0].min() == pytest.approx(-0.1) and v[:, 1].max() == pytest.approx(0.1)
    assert tk.triangle_areas(v, t).sum() == pytest.approx(0.04, rel=1e-12)
    assert np.allclose(_face_normals(v, t), [0, 0, 1], atol=1e-12)
    assert tk.open_edges(t).shape[0] == 4 * 20  # only the rim is open


def test_tet_boundary_surface_is_the_closed_outward_skin(coarse):
    m = coarse["grizzly_bar"]
    s = tet_boundary_surface(m)
    assert np.array_equal(s.vertices, m.nodes[s.node_ids])
    assert tk.open_edges(s.triangles).shape[0] == 0
    assert tk.surface_enclosed_volume(s.vertices - [0.375, 0, 0.006], s.triangles) == pytest.approx(BAR_VOLUME, rel=REL)
    a = _bar_areas()
    assert tk.triangle_areas(s.vertices, s.triangles).sum() == pytest.approx(sum(a.values()), rel=REL)
    tri_nodes = s.node_ids[s.triangles]
    assert all(np.isin(tri_nodes[k], m.tets[s.owner[k]]).all() for k in range(s.triangles.shape[0]))


# ---------------------------------------------------------------- command line

def _parse(argv):
    ap = argparse.ArgumentParser(prog="tetwear")
    mesh_cmd.add_parser(ap.add_subparsers())
    return ap.parse_args(argv)


def test_mesh_command_table_json_and_output(tmp_path, capsys):
    assert "tetwear.cli.commands.mesh_cmd" in COMMAND_MODULES
    out = tmp_path / "bar.msh"
    args = _parse(["mesh", str(SHIPPED["grizzly_bar"][0]), "--size", "0.012", "-o", str(out), "--json"])
    assert args.func(args) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["volume_m3"] == pytest.approx(BAR_VOLUME, rel=REL)
    assert rep["size_m"] == 0.012 and rep["surface_groups"] == {"anchor": rep["surface_groups"]["anchor"]}
    assert rep["warnings"] == [] and rep["boundary_closed"] is True
    assert meshing.load_msh(out).tets.shape[0] == rep["tetrahedra"]
    args = _parse(["mesh", str(out)])
    assert args.func(args) == 0
    table = capsys.readouterr().out
    for word in ("nodes", "tetrahedra", "exposed faces", "total volume", "dihedral angle", "edge shortest"):
        assert word in table


def test_mesh_command_warns_without_anchor_and_rejects_size_for_msh(tmp_path, capsys):
    p = _write(tmp_path, "box.geo", 'SetFactory("OpenCASCADE");\nBox(1) = {0,0,0, 1,1,1};\n')
    args = _parse(["mesh", str(p), "--size", "0.5"])
    assert args.func(args) == 0
    assert "no physical surface 'anchor'" in capsys.readouterr().out
    msh = tmp_path / "box.msh"
    meshing.write_msh(meshing.mesh_geo(p, 0.5), msh)
    args = _parse(["mesh", str(msh), "--size", "0.5"])
    with pytest.raises(InputError, match="--size given for a .msh"):
        args.func(args)


def test_importing_meshing_loads_neither_gmsh_nor_the_extension():
    code = ("import sys, tetwear.model.meshing, tetwear.model.surface_meshes, tetwear.cli.commands.mesh_cmd;"
            "print('tetwear._core' in sys.modules, 'gmsh' in sys.modules)")
    env_path = str(ROOT / "python")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={"PYTHONPATH": env_path, "PATH": "/usr/bin:/bin"})
    assert out.stdout.split() == ["False", "False"]
