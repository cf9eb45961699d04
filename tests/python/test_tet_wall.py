"""The tetrahedral wall from Python: built from gmsh meshes and scene files, and the dynamic tests
that need the engine -- the sliding sphere against Archard's law, fresh faces that must not kick a
resting sphere, the first through-hole of a thin plate under a focused stream, extremes, and
bit-exact checkpoints. Structured (Kuhn) meshes keep the dynamic tests deterministic and fast."""
import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from tetwear import _core as c
from tetwear.model import tet_kernels as tk
from tetwear.model.walls.tet.events import event_lines
from tetwear.errors import SceneError
from tetwear.run.output import wall_columns
from tetwear.model.scene import Scene

REPO = Path(__file__).resolve().parents[2]
G = 9.81


def box_mesh(nx, ny, nz, h, origin=(0.0, 0.0, 0.0)):
    """nx x ny x nz cubes of edge h, each split into the six Kuhn tets along its 000-111 diagonal
    (conforming across cubes). Returns nodes (N,3), tets (M,4) int64 (orientation mixed: the wall
    renumbers negative tets)."""
    o = np.asarray(origin, float)
    idx = lambda i, j, k: i + (nx + 1) * (j + (ny + 1) * k)
    nodes = np.array([o + h * np.array([i, j, k]) for k in range(nz + 1) for j in range(ny + 1)
                      for i in range(nx + 1)], float)
    tets = []
    for k, j, i in itertools.product(range(nz), range(ny), range(nx)):
        for perm in itertools.permutations(range(3)):
            corner = [i, j, k]
            t = [idx(*corner)]
            for axis in perm:
                corner[axis] += 1
                t.append(idx(*corner))
            tets.append(t)
    return nodes, np.array(tets, dtype=np.int64)


def faces_where(nodes, tets, pred):
    """Tet faces (K,3) int64 whose three nodes all satisfy pred(points (K,3,3)) -> (K,) bool."""
    f = tk.all_faces(tets)
    return np.ascontiguousarray(f[pred(nodes[f])], dtype=np.int64)


def simulation(tc=5e-4, restitution=0.3, friction=0.0, dt=0.0):
    cp = c.ContactParams()
    cp.collision_time_s = tc
    cp.restitution = restitution
    cp.sliding_friction = friction
    sp = c.SimulationParams()
    sp.contact = cp
    sp.gravity = (0.0, 0.0, -G)
    sp.dt_s = dt
    return c.Simulation(sp)


def assert_balanced(w, rel=1e-12):
    s = w.stats()
    total = s.total_debris_m3
    assert abs(s.balance_residual_m3) <= rel * max(total, 1e-300), s
    assert (s.live_volume_m3 + s.removed_volume_m3 + s.fragment_volume_m3
            == pytest.approx(s.initial_volume_m3, rel=rel, abs=0))


# --- construction --------------------------------------------------------------------------------

def test_wall_from_the_thin_plate_geo():
    from tetwear.model import meshing
    mesh = meshing.load_mesh(REPO / "meshes" / "thin_plate.geo", 0.005)
    w = c.TetWall(mesh.nodes, mesh.tets, mesh.anchor_faces, mesh.nowear_faces)
    s = w.stats()
    assert s.initial_volume_m3 == pytest.approx(0.1 * 0.1 * 0.004, rel=1e-12)
    assert (s.holes, s.components, s.euler_characteristic) == (0, 1, 1)
    assert s.live_elements == mesh.tets.shape[0]
    assert w.verify() == ""
    v, t = w.surface()
    faces, _, _ = mesh.boundary()
    assert t.shape[0] == faces.shape[0]           # the exposed surface is the mesh boundary
    pts, cells, fields = w.volume()
    assert cells.shape == mesh.tets.shape and np.all(fields["debris_fraction"] == 0)
    # nowear faces (the plate's rim) book their debris as unwearable
    fields = w.surface_fields()
    rim = int(np.flatnonzero(fields["nowear"] == 1)[0])
    w.deposit(rim, 1e-9, (1.0, 0.0, 0.0))
    w.update(0.0)
    assert w.stats().unwearable_debris_m3 == 1e-9 and w.stats().removed_elements == 0
    # Typed stats: the engine's field names; a misspelt one (or a stats.csv column name that is not
    # the field's) raises instead of reading as zero.
    s = w.stats()
    with pytest.raises(AttributeError):
        s.removed_volume_m
    with pytest.raises(AttributeError):
        s.debris_received_m3   # the column's name; the field is total_debris_m3
    cols = wall_columns(w)
    assert list(cols) == ["debris_received_m3", "removed_volume_m3", "held_debris_m3", "lost_debris_m3",
                          "unwearable_debris_m3", "fragment_volume_m3", "fragment_debris_m3", "balance_residual_m3",
                          "initial_volume_m3", "live_volume_m3", "live_elements", "removed_elements",
                          "fragment_elements", "fragments", "holes", "hole_events", "through_hole_events", "hole_closings",
                          "cavities", "components",
                          "euler_characteristic", "geometry_updates", "stale_features", "carry_limit_hits",
                          "collapse_moves", "collapse_clamps", "collapse_rejected_moves", "degenerate_removed",
                          "collapse_debt_m3", "extrapolated_debris_m3"]
    assert cols["debris_received_m3"] == s.total_debris_m3 == 1e-9 and cols["geometry_updates"] == s.updates


def test_scene_builds_a_tet_wall_and_names_bad_keys(tmp_path):
    geo = str(REPO / "meshes" / "thin_plate.geo")
    d = {"simulation": {"end_time_s": 0.01},
         "particles": [{"type": "lattice", "box_m": [[-0.01, -0.01, 0.01], [0.01, 0.01, 0.03]],
                        "radius_m": 0.003, "density_kg_m3": 2500.0}],
         "walls": [{"type": "tet", "geo": geo, "element_size_m": 0.005, "update_interval_steps": 2}],
         "wear": {"coefficient": 1e-6}}
    model = Scene.from_dict(d, source="s.toml", base_dir=tmp_path).build()
    wall = model.walls[0]
    assert wall.kind == "tet" and wall.update_interval_steps == 2 and wall.mode == "remove"
    model.run_steps(20)
    assert set(wall_columns(wall)) >= {"removed_volume_m3", "held_debris_m3", "lost_debris_m3", "holes", "fragments"}
    bad = dict(d, walls=[dict(d["walls"][0], mode="melt")])
    with pytest.raises(SceneError) as e:
        Scene.from_dict(bad, source="s.toml", base_dir=tmp_path)
    assert "walls[0].mode" in str(e.value)


# --- sliding sphere: Archard -------------------------------------------------------------------

@pytest.mark.parametrize("mode,interval,move_fraction", [("remove", 1, None), ("collapse", 10, 0.0),
                                                         ("collapse", 10, 0.25)])
def test_sliding_sphere_wears_what_archard_says(mode, interval, move_fraction):
    """A sphere of weight W = m g resting on a block and spinning at omega (surface speed v = omega R),
    frictionless so that the spin stays, slides on one spot: V = a K W v t / H (Archard; docs/validation.md).
    1. The wall's worn volume (removed + held) equals a K sum(W_i v_i dt) / H summed in Python from
       the engine's contact records (the W and v that acted) to 1e-9, and no debris is lost.
    2. It equals a K (m g)(omega R) t / H within 3%: the sphere sits in the pit it wears, where it
       rests on several tilted faces (sum |W_i| = m g / cos(theta), theta up to ~10 deg: ~1.5%)
       and sinks (its vertical momentum changes), so W is m g only on average.
    3. Removal mode lags by the debris held in partly worn tets. The sphere rests on up to four
       faces of its pit at once, so that is up to about one element per touched face: < 3 element
       volumes. Collapse mode with moves at every update (collapse_move_fraction 0) turns debris
       into removed volume as it arrives (to rounding); with deferred moves (a fraction f > 0)
       each face holds less than f of its element before they move, so the lag is below the
       removal bound scaled by f: < 3 f element volumes."""
    h = 0.005
    nodes, tets = box_mesh(12, 12, 4, h)
    extra = {} if move_fraction is None else {"collapse_move_fraction": move_fraction}
    w = c.TetWall(nodes, tets, mode=mode, update_interval_steps=interval, **extra)
    sim = simulation(tc=5e-4, restitution=0.2)
    sim.add_wall(w)
    R = 0.03
    sim.add_particle((6 * h + 7e-4, 6 * h + 3e-4, 4 * h + R - 1e-6), R, 2500.0)
    omega = 2.0 / R
    sim.particles.omega[0] = (0.0, omega, 0.0)
    sim.run_steps(500)                      # settle before wear starts
    a, K, H = 1.0, 1e-6, 1.0
    sim.set_wear_law(c.ArchardWear(coefficient=K, hardness_pa=H, acceleration=a))
    t0 = sim.time
    from_records = 0.0
    for _ in range(20000):
        sim.step()
        r = sim.wall_contacts()
        from_records += float(np.sum(a * K * r["normal_force"] * r["tangential_speed"] * r["dt"] / H))
    t = sim.time - t0
    s = w.stats()
    worn = s.removed_volume_m3 + s.held_debris_m3
    assert s.lost_debris_m3 == 0.0
    assert worn == pytest.approx(from_records, rel=1e-9)
    m = sim.particles.mass[0]
    archard = a * K * (m * G) * (omega * R) * t / H
    assert worn == pytest.approx(archard, rel=0.03)
    v_el = h ** 3 / 6
    assert archard / v_el > 40               # the test wears through many elements
    if mode == "remove":
        assert s.removed_elements > 30
        assert 0.0 <= worn - s.removed_volume_m3 < 3 * v_el
    else:
        assert s.collapse_moves > 0
        if move_fraction == 0.0:
            assert s.removed_volume_m3 == pytest.approx(worn, rel=1e-12)
        else:
            assert -1e-12 * worn <= worn - s.removed_volume_m3 < 3 * move_fraction * v_el
            # The moves are deferred: with fraction 0 every update moves (the sphere is always in
            # contact); here 118 moves in 2050 updates.
            assert s.collapse_moves < 0.25 * s.updates
    assert_balanced(w)
    assert w.verify() == ""


# --- fresh faces do not kick ---------------------------------------------------------------------

def test_collapse_pits_in_a_track_are_tunnels_not_through_holes():
    # The 1 mm sliding-sphere strip in collapse mode: by t = 1 s the track is about 0.7 mm deep in
    # the 10 mm strip, and its pits close loops under bridges of squeezed elements (tunnels). Which
    # sides of the wall a loop's removed space reaches is read from the faces as meshed: at their
    # current positions two faces squeezed upright on opposite sides of a pit face each other, and
    # three of these tunnels were logged as through-holes.
    scene = Scene.from_toml(REPO / "meshes/sweeps/sliding_sphere.toml").with_overrides(
        {"walls[0].element_size_m": 0.001, "walls[0].mode": "collapse", "walls[0].collapse_move_fraction": 0.25})
    m = scene.build(threads=1)
    m.sim.run_until(1.0)
    events = m.walls[0].hole_events()
    assert len(events) >= 10
    assert [e["number"] for e in events if e["through"]] == []


@pytest.mark.parametrize("move_fraction", [0.0, 1e-3])
def test_fine_strip_runs_its_five_strokes_in_collapse_mode(move_fraction, tmp_path):
    """The 1 mm sliding-sphere strip (164,000 elements) at a = 1 runs its 2 s in collapse mode through
    `tetwear run`'s driver, whose guard looks every 1000 steps and at every output: no stop, the debris
    balance exact to 1e-12, the removed volume at least 0.9 of the debris (0.955 and 0.958 on this code)
    and at most 5% of it lost (1.9% and 1.6%). Moves that took only the ripe faces and their neighbours
    stopped this run at f = 0 (62% of a window's debris lost), and moves of the ripe faces' nodes alone
    stopped it at f = 1e-3 (docs/collapse_mode.md, "Moves of the ripe faces only")."""
    from tetwear.run.runner import Run
    scene = Scene.from_toml(REPO / "meshes/sweeps/sliding_sphere.toml").with_overrides(
        {"walls[0].element_size_m": 0.001, "walls[0].mode": "collapse",
         "walls[0].collapse_move_fraction": move_fraction})
    model = Run(scene, tmp_path / "run", quiet=True).run()
    s = model.walls[0].stats()
    assert model.sim.time == pytest.approx(2.0)
    assert abs(s.balance_residual_m3) <= 1e-12 * s.total_debris_m3
    assert s.removed_volume_m3 >= 0.9 * s.total_debris_m3
    assert s.lost_debris_m3 <= 0.05 * s.total_debris_m3


def test_collapse_moves_stay_within_a_quarter_element_and_do_not_throw_the_sphere():
    # The 2 mm sliding-sphere strip, collapse mode with deferred moves (f = 0.25) at a = 10. Around
    # t = 0.37 s, after single elements fell off the track as fragments, debris left on faces squeezed
    # small asked their nodes for 1.4-2.7 mm in one update (an element is 2 mm); a flank face swung up
    # into the sphere and threw it 5 mm above the strip (vz +0.44 m/s). Now no node travels more than a
    # quarter of its element size (the smallest cbrt(6 V0) of the tets at it) per update (asserted
    # node by node, the rule itself), and the load-controlled sphere (friction off, restitution 0.1)
    # is not thrown: its vertical speed stays below 0.2 m/s. Why that bound: resting on a track that
    # sinks by wear and rocks over element-sized facets it moves at 0.01-0.05 m/s, and where whole
    # elements go from under it single steps reach 0.05-0.09 m/s in removal mode and 0.04-0.08 m/s
    # in collapse mode over one stroke at a = 5-12 (up to 0.32 m/s before a contact's overlap was
    # bounded by the sphere's travel: docs/collapse_mode.md, "What throws the sphere"; such peaks
    # are draws of the trajectory, which any change of it moves). The throw this test was written
    # for was 0.44 m/s.
    scene = Scene.from_toml(REPO / "meshes/sweeps/sliding_sphere.toml").with_overrides(
        {"walls[0].element_size_m": 0.002, "walls[0].mode": "collapse",
         "walls[0].collapse_move_fraction": 0.25, "wear.acceleration": 10.0})
    m = scene.build(threads=1)
    sim, w = m.sim, m.walls[0]
    tets = np.asarray(w.tets)
    size = np.cbrt(6.0 * np.asarray(w.element_volumes))
    limit = np.full(w.node_count, np.inf)
    for k in range(4):
        np.minimum.at(limit, tets[:, k], 0.25 * size)
    sim.run_until(0.33)
    prev = np.asarray(w.nodes)
    worst, vz_max, moves = 0.0, 0.0, 0
    while sim.time < 0.41:
        sim.run_steps(1)                 # update_interval_steps = 1: at most one update per step
        now = np.asarray(w.nodes)
        step = np.linalg.norm(now - prev, axis=1)
        prev = now
        moves += int(step.max() > 0.0)
        worst = max(worst, float((step / limit).max()))
        vz_max = max(vz_max, float(sim.particles.velocity[0][2]))
    assert moves > 50
    assert worst <= 1.0 + 1e-9
    assert vz_max < 0.2
    assert_balanced(w)


@pytest.mark.parametrize("cubes,radius", [((1, 1, 6), 0.006), ((3, 3, 4), 0.012)])
def test_fresh_faces_do_not_kick(cubes, radius):
    """A sphere resting on a column (or a block) of elements; the element under it is removed, one
    after another, until the sphere has fallen through. The faces uncovered lie inside the old
    solid, so a new contact is never deeper than the contact it replaces: the sphere never rises
    above its starting height and its energy (kinetic + gravitational + contact spring) never
    exceeds the start's, beyond rounding. The 12 mm sphere on 10 mm elements sinks into the pits
    it leaves and meets their side faces as they are uncovered (the sideways exposure)."""
    h = 0.01
    nx, ny, nz = cubes
    nodes, tets = box_mesh(nx, ny, nz, h)
    w = c.TetWall(nodes, tets)
    sim = simulation(tc=1e-3, restitution=0.3)
    sim.add_wall(w)
    x0 = (0.5 * nx * h + 1.3e-3, 0.5 * ny * h + 0.7e-3, nz * h + radius - 1e-5)
    sim.add_particle(x0, radius, 2500.0)
    m = sim.particles.mass[0]

    def energy():
        st = sim.stats()
        return st.kinetic_energy + m * G * sim.particles.position[0][2] + st.elastic_energy

    sim.run_steps(2000)                     # come to rest
    z0, e0 = sim.particles.position[0][2], energy()
    removed = 0
    z_max, e_max = z0, e0
    for _ in range(200):
        x = tuple(sim.particles.position[0])
        touching = w.touches(x, radius)
        if not touching:
            if x[2] < -radius:
                break                       # fell through
            sim.run_steps(50)
            continue
        tri = max(touching, key=lambda q: q["overlap"])["feature"]
        tet, _ = w.face_of_triangle(tri)
        w.deposit(tri, w.element_volumes[tet] - w.element_debris[tet], tuple(touching[0]["normal"]))
        removed += 1
        for _ in range(800):
            sim.step()
            z_max = max(z_max, sim.particles.position[0][2])
            e_max = max(e_max, energy())
    assert removed >= 3
    assert sim.particles.position[0][2] < 0.0   # fell through the column or off its worn top
    assert z_max <= z0 + 1e-12
    assert e_max <= e0 * (1 + 1e-12)
    assert w.verify() == ""


# --- thin plate under a focused stream -----------------------------------------------------------

@pytest.mark.parametrize("mode,seed", [("remove", 3), ("collapse", 3), ("collapse", 5)])
def test_thin_plate_first_hole_where_and_when_the_stream_says(mode, seed):
    """A rim-held plate 2 elements thick (T = 4 mm, h = 2 mm) under a focused oblique stream. From
    the engine's contact records the debris is binned on the top face (bins of h x h): the local
    wear depth D(x, t) = debris / bin area. The first through-hole must open where the stream's
    debris lands (within its RMS spread plus one element of the debris-weighted centre) and at a
    time when the deepest D lies within T -/+ h, D as each mode resolves it:
    - removal: per bin. Whole elements are removed, so the depth at which a chain of elements
      through the plate is gone is resolved to one element size.
    - collapse: D averaged over a node's star (the 2 x 2 bins around a mesh node). A node moves by
      the debris of its faces over its share of their area, so the surface sinks by the star's mean
      depth, not by the deepest bin's. (Per bin, collapse mode opened after the deepest bin had
      passed T + h in 3 of 5 seeds, by 4-39 ms; the star mean had reached T + h in none.)
    Collapse mode is judged over two seeds of the stream. The run then
    goes on for 20 ms: the hole stays open for at least 5 ms, the removed volume rises, the balance
    stays exact, and hole numbers run 1, 2, ... in opening order. (The stream lands 5 mm from the rim:
    14-35 ms after opening, as the seed has it, the hole has grown into the rim and is a notch, no
    longer a hole, and is logged as closed.)"""
    h, nz, L = 0.002, 2, 0.04
    T = nz * h
    n = int(round(L / h))
    nodes, tets = box_mesh(n, n, nz, h, origin=(-L / 2, -L / 2, 0.0))
    rim = faces_where(nodes, tets, lambda p: np.any([np.all(np.abs(p[:, :, ax] - s * L / 2) < 1e-12, axis=1)
                                                     for ax in (0, 1) for s in (-1, 1)], axis=0))
    w = c.TetWall(nodes, tets, rim, mode=mode)
    sim = simulation(tc=5e-4, restitution=0.3, friction=0.3)
    sim.add_wall(w)
    sim.add_inserter(c.BoxInserter((-0.002, -0.002, T + 0.01), (0.002, 0.002, T + 0.02), 0.0015, 0.0015,
                                   2500.0, rate_per_s=2000.0, seed=seed, initial_velocity=(1.5, 0.0, -1.5)))
    sim.add_deletion((0.0, 0.0, -1.0), 0.01)
    for ax, sgn in itertools.product((0, 1), (1.0, -1.0)):
        normal = [0.0, 0.0, 0.0]
        normal[ax] = sgn
        sim.add_deletion(tuple(normal), L / 2 + 0.005)
    a, K, H = 200.0, 1e-6, 1.0
    sim.set_wear_law(c.ArchardWear(coefficient=K, hardness_pa=H, acceleration=a))
    depth = np.zeros((n, n))
    pos_sum, pos2_sum, q_sum = np.zeros(2), 0.0, 0.0
    t_lo = t_hi = None
    def through():   # tunnels (loops under a bridge at the worn face) may open first; they are not holes
        return [h for h in w.hole_events() if h["through"]]

    while sim.time < 0.3 and not through():
        sim.step()
        r = sim.wall_contacts()
        if len(r["feature"]) == 0:
            continue
        q = a * K * r["normal_force"] * r["tangential_speed"] * r["dt"] / H
        p = r["point_body"][:, :2]
        ij = np.clip(((p + L / 2) / h).astype(int), 0, n - 1)
        np.add.at(depth, (ij[:, 0], ij[:, 1]), q / h ** 2)
        pos_sum += q @ p
        pos2_sum += float(q @ np.sum(p ** 2, axis=1))
        q_sum += float(q.sum())
        resolved = depth if mode == "remove" else 0.25 * (depth[:-1, :-1] + depth[1:, :-1] + depth[:-1, 1:] + depth[1:, 1:])
        if t_lo is None and resolved.max() >= T - h:
            t_lo = sim.time
        if t_hi is None and resolved.max() >= T + h:
            t_hi = sim.time
    holes = through()
    assert holes, "no through-hole within 0.3 s"
    hole = holes[0]
    assert t_lo is not None and hole["time_s"] >= t_lo
    assert t_hi is None or hole["time_s"] <= t_hi
    centre = pos_sum / q_sum
    rms = math.sqrt(max(pos2_sum / q_sum - centre @ centre, 0.0))
    assert np.linalg.norm(np.array(hole["position"][:2]) - centre) <= rms + h
    assert abs(centre[0] - 0.015) < 0.004       # the stream lands ~15 mm downstream of the nozzle
    assert w.stats().holes >= 1
    assert_balanced(w)
    assert w.verify(False) == ""
    assert any(f"through-hole {hole['number']} opened" in e for e in event_lines(w))
    removed_at_hole = w.stats().removed_volume_m3
    while sim.time < hole["time_s"] + 0.02:
        sim.step()
    s = w.stats()
    # The hole stays open for at least 5 ms (500 updates: no flicker of the topology) and the plate
    # goes on wearing; it may have become a notch since (above).
    closed = [e["time_s"] for e in w.hole_closings() if e["number"] == hole["number"]]
    assert not closed or closed[0] >= hole["time_s"] + 0.005
    assert s.removed_volume_m3 > removed_at_hole
    assert [e["number"] for e in w.hole_events()] == list(range(1, len(w.hole_events()) + 1))
    assert s.holes == len(w.hole_events()) - len(w.hole_closings())
    assert_balanced(w)
    assert w.verify(False) == ""


# --- extremes ------------------------------------------------------------------------------------

@pytest.mark.parametrize("case", ["acceleration_1e6", "particles_0.1x", "particles_10x", "one_element_thick"])
def test_extremes_stay_finite_and_conservative(case):
    """Extremes (issue 4): a wear acceleration of 1e6 (hundreds of elements per update), particles
    0.1x and 10x the element size, a plate one element thick. Each must stay finite (no NaN, no
    particle faster than it could get from falling and the stream: 10 m/s) and conservative (the
    balance to 1e-12), with a consistent wall."""
    h = 0.004
    nz = 1 if case == "one_element_thick" else 2
    L = 0.04
    n = int(round(L / h))
    nodes, tets = box_mesh(n, n, nz, h, origin=(-L / 2, -L / 2, 0.0))
    w = c.TetWall(nodes, tets)
    sim = simulation(tc=5e-4, restitution=0.3, friction=0.3, dt=1e-5)
    sim.add_wall(w)
    top = nz * h
    radius = {"particles_0.1x": 0.1 * h, "particles_10x": 10 * h}.get(case, 0.5 * h)
    if case == "particles_10x":
        sim.add_particle((0.0, 0.0, top + radius + 0.002), radius, 2500.0, (0.5, 0.0, -0.5))
    else:
        sim.add_inserter(c.BoxInserter((-0.004, -0.004, top + 0.005), (0.004, 0.004, top + 0.015), radius, radius,
                                       2500.0, rate_per_s=3000.0, seed=5, initial_velocity=(1.0, 0.0, -1.0)))
    sim.add_deletion((0.0, 0.0, -1.0), 0.02)
    a = 1e6 if case == "acceleration_1e6" else 2e3
    if case == "particles_0.1x":
        a = 1e5                              # tiny particles carry ~1000x less load
    sim.set_wear_law(c.ArchardWear(coefficient=1e-6, hardness_pa=1.0, acceleration=a))
    removed_per_update = []
    for _ in range(40):
        before = w.stats().removed_elements
        sim.run_steps(50)
        removed_per_update.append(w.stats().removed_elements - before)
        x, v = sim.particles.position, sim.particles.velocity
        assert np.all(np.isfinite(x)) and np.all(np.isfinite(v))
        assert np.all(np.linalg.norm(v, axis=1) < 10.0)
        assert_balanced(w)
    s = w.stats()
    assert s.removed_elements > 0
    if case == "acceleration_1e6":
        assert max(removed_per_update) > 100  # hundreds of elements within 50 steps
    assert w.verify(False) == ""


# --- checkpoints ---------------------------------------------------------------------------------

@pytest.mark.parametrize("mode", ["remove", "collapse"])
def test_checkpoint_resumes_bit_exactly(mode):
    h, L = 0.004, 0.04
    n = int(round(L / h))
    nodes, tets = box_mesh(n, n, 2, h, origin=(-L / 2, -L / 2, 0.0))

    def build():
        w = c.TetWall(nodes, tets, mode=mode, update_interval_steps=3)
        sim = simulation(tc=5e-4, restitution=0.3, friction=0.3, dt=1e-5)
        sim.add_wall(w)
        sim.add_inserter(c.BoxInserter((-0.004, -0.004, 0.013), (0.004, 0.004, 0.023), 0.002, 0.002, 2500.0,
                                       rate_per_s=3000.0, seed=5, initial_velocity=(1.0, 0.0, -1.0)))
        sim.set_wear_law(c.ArchardWear(coefficient=1e-6, hardness_pa=1.0, acceleration=3e3))
        return sim, w

    a_sim, a_wall = build()
    a_sim.run_steps(700)
    state = a_sim.save_state()
    b_sim, b_wall = build()
    b_sim.load_state(state)
    a_sim.run_steps(700)
    b_sim.run_steps(700)
    assert a_wall.stats().removed_elements > 0
    assert a_wall.save_state() == b_wall.save_state()
    assert a_sim.save_state() == b_sim.save_state()


# --- the demo in collapse mode --------------------------------------------------------------------

def test_demo_breaks_through_in_collapse_mode():
    """The demo's sheet (python/tetwear/scenes/demo.toml) in collapse mode, its wear accelerated 4x
    (a = 1.6e9 instead of 4e8) so that the breakthrough comes within a short run; the stability guard
    checks every chunk as in `tetwear run`. A hole must open near the stream's centre line (within
    15 mm, as in the removal-mode demo test), stay open and keep growing to the end (t = 0.2 s), with
    no guard stop, hole numbers 1, 2, ... and the debris balance exact to 1e-12."""
    from tetwear.model.stability import Monitor
    scene = Scene.from_toml(REPO / "python/tetwear/scenes/demo.toml").with_overrides(
        {"walls[0].mode": "collapse", "wear.acceleration": 1.6e9})
    model = scene.build(threads=1)
    monitor = Monitor(model)
    w = model.walls[0]
    removed_at_hole = None
    while model.sim.time < 0.2:
        model.run_steps(1000)
        monitor.check()
        s = w.stats()
        if removed_at_hole is None and s.holes > 0:
            removed_at_hole = s.removed_volume_m3
    assert removed_at_hole is not None, "no hole by t = 0.2 s"
    s = w.stats()
    assert s.holes >= 1
    assert s.removed_volume_m3 > removed_at_hole
    first = w.hole_events()[0]
    assert np.hypot(*first["position_body"][:2]) < 0.015
    assert [e["number"] for e in w.hole_events()] == list(range(1, len(w.hole_events()) + 1))
    assert abs(s.balance_residual_m3) <= 1e-12 * s.total_debris_m3


# --- the guard names the measured safe acceleration ----------------------------------------------

@pytest.mark.parametrize("mode,move_fraction,named", [
    ("remove", None, "removal mode"),
    ("collapse", 0.0, "collapse mode (collapse_move_fraction = 0)"),
    ("collapse", 0.25, "collapse mode (collapse_move_fraction = 0.25; measured at 0.25)")])
def test_guard_names_the_strip_measurement_for_the_element_size_and_mode(mode, move_fraction, named, tmp_path):
    """Nine spheres sliding at 1 m/s on a 6-layer periodic plate of 2.5 mm Kuhn cubes at a = 1e6 (the
    extremes case): the tet guard stops the run. Its message keeps the window's own safe range and adds
    what the sliding-sphere strip measured for this element size (h = cbrt(6 V) of the mean element:
    exactly 2.5 mm here) and mode, with where the table is (docs/collapse_mode.md)."""
    from tetwear.experiments.studies import extremes as ex
    from tetwear.model.walls.tet import guard as tg
    base = next(k for k in ex.CASES if k.knob == "wear acceleration (tet, removal)" and k.value == "1e6")

    def build(work):
        raw = base.build(work)
        raw["walls"][0]["mode"] = mode
        if move_fraction is not None:
            raw["walls"][0]["collapse_move_fraction"] = move_fraction
        return raw

    case = ex.Case(base.knob, base.value, build, base.time_s)
    out = ex.run_case(case, tmp_path)
    assert out.status == "stopped", out.message
    msg = out.message
    assert "\n" not in msg
    assert "found no material behind the elements it wore" in msg           # the existing wording stays
    assert "safe range: wear.acceleration <= about " in msg and "at update_interval_steps = 1" in msg
    assert "this wall's elements are h = 2.5 mm" in msg
    # the nearest size measured on the strip (gmsh's 2 mm: cbrt(6 V) = 2.21 mm), this mode's row
    assert "on the sliding-sphere strip, in runs of one stroke (0.4 s; longer runs may stop at smaller a), elements " \
           "of h = 2 mm (cbrt(6 V) = 2.21 mm) in " + named in msg
    assert "this window's debris per update was " in msg and tg.STRIP_DOC in msg
    assert tg.element_size(4e-5, 3750) == pytest.approx(0.004)            # cbrt(6 V): V = h^3 / 6


def test_guard_measured_range_picks_the_nearest_strip_row_and_says_when_outside():
    from tetwear.model.walls.tet import guard as tg
    assert "elements of h = 1 mm (cbrt(6 V) = 1.13 mm) in collapse mode (collapse_move_fraction = 0.001; " \
           "measured at 0.001) ran to a = 12 and stopped at a = 15" in tg.measured_range(1.1e-3, "collapse", 1e-3)
    assert "(collapse_move_fraction = 0) ran at every a up to 15, the largest tried" \
        in tg.measured_range(1.1e-3, "collapse", 0.0)
    assert "h = 1.5 mm (cbrt(6 V) = 1.68 mm) in collapse mode (collapse_move_fraction = 0.01; measured at 0.001) " \
           "ran at every a up to 15" in tg.measured_range(1.7e-3, "collapse", 0.01)
    assert "in removal mode ran to a = 12.25 and stopped at a = 15" in tg.measured_range(1.1e-3, "remove")
    assert "(collapse_move_fraction = 0.25; measured at 0.25) ran to a = 12 and stopped at a = 15" \
        in tg.measured_range(1.1e-3, "collapse", 0.25)
    assert "(collapse_move_fraction = 0.25; measured at 0.25) ran at every a up to 15, the largest tried" \
        in tg.measured_range(4.2e-3, "collapse", 0.25)
    far = tg.measured_range(0.03, "remove")
    assert "h = 4 mm" in far and "measured at cbrt(6 V) = 1.13-4.22 mm only" in far
    assert "this window" not in far                       # no window figures given, none stated
