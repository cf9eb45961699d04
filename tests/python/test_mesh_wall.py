"""The mesh wall from Python: numpy arrays in, STL files (ASCII and binary), gmsh surface meshes,
contacts, fields, errors, and a sphere resting on a mesh floor in a Simulation."""
import math
import struct

import numpy as np
import pytest

c = pytest.importorskip("tetwear._core")


def square(n, L=1.0, z=0.0):
    """The square [0, L]^2 at height z as n x n cells of two triangles, normals +z."""
    x = np.linspace(0.0, L, n + 1)
    X, Y = np.meshgrid(x, x)
    v = np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, z)])
    i, j = np.meshgrid(np.arange(n), np.arange(n))
    a = (j * (n + 1) + i).ravel()
    t = np.concatenate([np.column_stack([a, a + 1, a + n + 2]), np.column_stack([a, a + n + 2, a + n + 1])])
    return v, t


CUBE_V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float)
CUBE_T = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                   [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])


def facet_normals(v, t):
    n = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    return n / np.linalg.norm(n, axis=1)[:, None]


def write_ascii_stl(path, v, t, scale=1.0):
    lines = ["solid test"]
    for tri, n in zip(t, facet_normals(v, t)):
        lines.append(f"facet normal {float(n[0])!r} {float(n[1])!r} {float(n[2])!r}\n outer loop")
        lines += [f"  vertex {float(x) * scale!r} {float(y) * scale!r} {float(z) * scale!r}" for x, y, z in v[tri]]
        lines.append(" endloop\nendfacet")
    lines.append("endsolid test")
    path.write_text("\n".join(lines) + "\n")


def write_binary_stl(path, v, t):
    out = bytearray(b"solid header of a binary file".ljust(80, b" "))
    out += struct.pack("<I", len(t))
    for tri, n in zip(t, facet_normals(v, t)):
        out += struct.pack("<12fH", *n, *v[tri].ravel(), 0)
    path.write_bytes(bytes(out))


def signed_volume(v, t):
    return float(np.einsum("ij,ij->i", v[t[:, 0]], np.cross(v[t[:, 1]], v[t[:, 2]])).sum() / 6.0)


def test_mesh_wall_from_arrays_touches_once_on_a_tessellated_plane():
    v, t = square(40)
    for tris in (t.astype(np.int32), t.astype(np.int64)):
        wall = c.MeshWall(v, tris)
        assert wall.kind == "mesh"
        # A sphere over a vertex, over an edge and over a face: one contact, the plane's.
        for x in ((0.5, 0.5, 0.04), (0.5125, 0.5, 0.04), (0.51, 0.505, 0.04)):
            touches = wall.touches(x, 0.05)
            assert len(touches) == 1
            assert touches[0]["normal"] == pytest.approx((0, 0, 1), abs=1e-15)
            assert touches[0]["overlap"] == pytest.approx(0.01, abs=1e-15)
            assert 0 <= touches[0]["feature"] < len(t)
    # The mesh underneath: sizes, live triangles, the index.
    mesh = wall.mesh
    assert mesh.live_triangle_count == len(t) and mesh.vertex_count == len(v)
    tris, ids = mesh.live_triangles()
    assert np.array_equal(tris, t) and np.array_equal(ids, np.arange(len(t)))
    stats = mesh.index_stats()
    assert stats["cell_size_m"] > 0 and stats["entries"] >= len(t)


def test_bad_arrays_name_what_is_wrong():
    v, t = square(2)
    with pytest.raises(ValueError, match=r"vertices: expected an array of shape \(V, 3\)"):
        c.MeshWall(v[:, :2].copy(), t)
    with pytest.raises(ValueError, match="uses vertex 99"):
        c.MeshWall(v, np.array([[0, 1, 99]]))
    with pytest.raises(ValueError, match="repeats a vertex"):
        c.MeshWall(v, np.array([[0, 1, 1]]))


def test_local_updates_from_python():
    v, t = square(10)
    mesh = c.TriangleMesh(v, t)
    hit = mesh.touches((0.57, 0.54, 0.01), 0.02)  # inside the lower-right triangle of cell (5, 5)
    assert len(hit) == 1
    t0 = hit[0]["feature"]
    mesh.remove_triangle(t0)
    assert not mesh.alive(t0) and mesh.live_triangle_count == len(t) - 1
    # The hole is covered by neighbours' edges: the sphere now touches the rim of the hole.
    assert all(h["feature"] != t0 for h in mesh.touches((0.57, 0.54, 0.01), 0.02))
    assert mesh.add_triangle(*t[t0]) == t0  # the freed id is reused
    mesh.move_vertices([0, 1], np.array([[0.0, 0.0, 0.1], [0.1, 0.0, 0.1]]))
    assert mesh.vertices[1] == pytest.approx((0.1, 0.0, 0.1))


def test_stl_ascii_and_binary_give_the_same_closed_outward_surface(tmp_path):
    # The cube as facets with their own corners; one facet wound backwards (its normal is right).
    t = CUBE_T.copy()
    ascii_path, binary_path = tmp_path / "cube.stl", tmp_path / "cube_bin.stl"
    write_ascii_stl(ascii_path, CUBE_V, t)
    text = ascii_path.read_text().split("\n")
    # Reverse the winding of the first facet: swap its 2nd and 3rd vertex lines.
    first = [i for i, line in enumerate(text) if "vertex" in line][:3]
    text[first[1]], text[first[2]] = text[first[2]], text[first[1]]
    ascii_path.write_text("\n".join(text))
    write_binary_stl(binary_path, CUBE_V, CUBE_T)
    a = c.read_stl(str(ascii_path))
    b = c.read_stl(str(binary_path))
    assert not a["binary"] and b["binary"]
    assert a["flipped"] == 1 and b["flipped"] == 0
    for s in (a, b):
        assert s["vertices"].shape == (8, 3) and s["triangles"].shape == (12, 3)
        assert signed_volume(s["vertices"], s["triangles"]) == pytest.approx(1.0, abs=1e-6)
    # Millimetre files scale to metres; the wall built from the path touches like the arrays.
    write_ascii_stl(tmp_path / "cube_mm.stl", CUBE_V, CUBE_T, scale=1000.0)
    wall = c.MeshWall.from_stl(str(tmp_path / "cube_mm.stl"), scale=1e-3)
    touches = wall.touches((0.5, 0.5, 1.04), 0.05)
    assert len(touches) == 1 and touches[0]["normal"] == pytest.approx((0, 0, 1), abs=1e-12)


def test_stl_errors_name_the_file(tmp_path):
    bad = tmp_path / "broken.stl"
    bad.write_text("solid x\nfacet normal 0 0 1\n outer loop\n vertex 0 0 zero\n")
    with pytest.raises(RuntimeError, match=r"broken\.stl: line 4: expected a vertex coordinate"):
        c.read_stl(str(bad))
    cut = tmp_path / "cut.stl"
    write_binary_stl(cut, CUBE_V, CUBE_T)
    cut.write_bytes(cut.read_bytes()[:-10])
    with pytest.raises(RuntimeError, match=r"cut\.stl: .*bytes"):
        c.MeshWall.from_stl(str(cut))
    with pytest.raises(RuntimeError, match="cannot open"):
        c.read_stl(str(tmp_path / "missing.stl"))


def test_gmsh_surface_mesh_becomes_a_wall():
    gmsh = pytest.importorskip("gmsh")
    started = gmsh.isInitialized()
    if not started:
        gmsh.initialize(["-noenv"])
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("mesh_wall_box")
        gmsh.model.occ.addBox(0, 0, 0, 1, 0.5, 0.25)
        gmsh.model.occ.synchronize()
        gmsh.option.setNumber("Mesh.MeshSizeMax", 0.1)
        gmsh.model.mesh.generate(2)
        tags, coords, _ = gmsh.model.mesh.getNodes()
        _, tri_nodes = gmsh.model.mesh.getElementsByType(2)
        gmsh.model.remove()
    finally:
        if not started:
            gmsh.finalize()
    wall = c.MeshWall.from_gmsh(tags, coords, tri_nodes)
    v, t = wall.surface()
    assert len(t) == len(tri_nodes) // 3 > 50
    # A closed surface: every edge used by exactly two triangles; its volume is the box's.
    edges = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.all(counts == 2)
    assert abs(signed_volume(v, t)) == pytest.approx(0.125, rel=1e-12)
    # Two-sided contacts: above the top face, one contact pointing up.
    touches = wall.touches((0.5, 0.25, 0.27), 0.03)
    assert len(touches) == 1 and touches[0]["normal"] == pytest.approx((0, 0, 1), abs=1e-12)
    with pytest.raises(ValueError, match="not among the node tags"):
        c.MeshWall.from_gmsh(tags, coords, np.array([1, 2, 10**9], dtype=np.uint64))


def test_resting_sphere_on_a_mesh_floor_carries_its_weight_and_fields_follow_the_pose():
    # Soft contact (overlap at rest 2 mm, two triangle sizes): settled after 80 collision times
    # (restitution 0.5: amplitude 0.5^80), the floor carries the weight to 1e-9.
    v, t = square(100)
    g, delta, e = 9.81, 0.002, 0.5
    cp = c.ContactParams()
    cp.collision_time_s = math.sqrt(delta * (math.pi ** 2 + math.log(e) ** 2) / g)
    cp.restitution = e
    cp.sliding_friction = 0.3
    sp = c.SimulationParams()
    sp.contact = cp
    sp.dt_s = cp.collision_time_s / 50
    sim = c.Simulation(sp)
    wall = c.MeshWall(v, t)
    sim.add_wall(wall)
    sim.add_particle((0.5, 0.5, 0.05 - 0.5 * delta), 0.05, 1000.0)
    sim.run_until(80 * cp.collision_time_s)
    weight = sim.particles.mass[0] * g
    assert sim.wall_force(0)[2] / -weight == pytest.approx(1.0, abs=1e-9)
    assert sim.stats().wall_contacts == 1
    # Fields: one contact per step on the triangle under the sphere, carrying the weight.
    wall.reset_fields()
    sim.run_steps(100)
    fields = wall.surface_fields()
    assert set(fields) == {"contact_count", "normal_force_sum_n", "normal_impulse_n_s"}
    assert all(len(f) == len(t) for f in fields.values())
    assert fields["contact_count"].sum() == 100 and fields["contact_count"].max() == 100
    assert fields["normal_force_sum_n"].sum() / (100 * weight) == pytest.approx(1.0, abs=1e-9)
    # The surface follows the wall's pose.
    wall.set_motion(c.Motion(direction=(0, 0, 1), law="linear", speed_m_s=0.5))
    wall.set_time(2.0)
    moved, tris = wall.surface()
    assert moved[:, 2] == pytest.approx(np.full(len(v), 1.0))
    assert np.array_equal(tris, t)


def test_mesh_wall_checkpoint_round_trip():
    v, t = square(20)
    def build():
        cp = c.ContactParams()
        cp.collision_time_s = 2e-3
        cp.sliding_friction = 0.4
        sp = c.SimulationParams()
        sp.contact = cp
        sim = c.Simulation(sp)
        sim.add_wall(c.MeshWall(v, t))
        for i in range(10):
            sim.add_particle((0.1 + 0.07 * i, 0.5, 0.011), 0.01, 2500.0, v=(0.2, 0.05 * i, 0.0))
        return sim
    a = build()
    a.run_steps(200)
    state = a.save_state()
    a.run_steps(200)
    b = build()
    b.load_state(state)
    b.run_steps(200)
    assert np.array_equal(a.particles.position, b.particles.position)
