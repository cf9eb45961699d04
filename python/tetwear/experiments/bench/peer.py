"""`tetwear bench peer`: one granular bed in tetwear and in LIGGGHTS, side by side.

The bed: layers of 32 x 32 spheres (r = 25 mm, rho = 2500 kg/m^3) on a lattice of 0.06 m, layers
0.054 m apart, jittered +-4 mm in x and y; Hertz-Mindlin with E = 5e7 Pa, nu = 0.3, e = 0.3,
mu = 0.25 and tangential history; dt = 1e-5 s, skin 5 mm, gravity. The floor is an analytic plane
z = 0 or a flat 2 x 2 m STL plate of 2,048 or 20,000 triangles, inside four planes x, y = +-1 m.

The bench writes both codes' inputs into one folder: spheres.csv (the jittered lattice, the same
centres for both), floor_<n>.stl, scene_<case>.toml (tetwear) and in_<case>.liggghts with
spheres.data (LIGGGHTS). Each case settles for --settle-steps, then --steps are timed in --blocks
equal blocks, and each code's rate is that of its fastest block: on a shared machine a burst of
other load slows some blocks, and the fastest is the least disturbed (the whole run's rates are
reported too, as `..._whole_...`). The codes run one after the other, alternating which goes first
from case to case, so both see the machine in the same state; each ratio is measured within one
invocation. With --rounds R each case runs R times in both codes, the order alternating from round
to round, and each code's fastest block over all rounds counts. After settling, both codes report
the bed's mean and top sphere height, translational kinetic energy and sphere-sphere contact count,
so that a reader can check that both simulated the same bed.

Without `liggghts` on PATH tetwear runs alone and the output says so."""
from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from tetwear.experiments.bench.common import report

RADIUS_M = 0.025
DENSITY = 2500.0
SPACING_M = 0.06
LAYER_M = 0.054
JITTER_M = 0.004
PER_SIDE = 32
FIRST_LAYER_Z_M = RADIUS_M + 0.005      # 5 mm above the floor
YOUNGS_PA = 5e7
POISSON = 0.3
RESTITUTION = 0.3
FRICTION = 0.25
DT_S = 1e-5
SKIN_M = 0.005
GRAVITY = 9.81
HALF_WIDTH_M = 1.0                      # side planes and floor plate at x, y = +-1 m
FLOORS = {"plane": 0, "stl2048": 2048, "stl20000": 20000}
SIZES = (2048, 10240)
TWO_CORE_CASE = "stl2048_10240"         # two threads against mpirun -np 2

_LOOP = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")


def add_parser(sub) -> None:
    p = sub.add_parser("peer", help="the same bed in tetwear and LIGGGHTS, interleaved (particle-steps/s, ratios)")
    p.add_argument("--settle-steps", type=int, default=20000, help="steps before timing (default 20000)")
    p.add_argument("--steps", type=int, default=20000, help="timed steps (default 20000)")
    p.add_argument("--blocks", type=int, default=5,
                   help="timed blocks the steps are split into; each code's fastest block counts (default 5)")
    p.add_argument("--rounds", type=int, default=1,
                   help="times each case runs in both codes, alternating which goes first; each code's fastest "
                        "block over all rounds counts, so that one slow minute on this machine does not decide "
                        "a ratio (default 1)")
    p.add_argument("--spheres", default=",".join(map(str, SIZES)),
                   help="sphere counts, comma-separated (default 2048,10240; layers of 32 x 32, the last "
                        "one partial)")
    p.add_argument("--cases", default="",
                   help="only these cases, comma-separated, e.g. plane_2048,stl2048_10240,two_stl2048_10240 "
                        "(default: every floor at every sphere count and the two-core case)")
    p.add_argument("--no-liggghts", action="store_true", help="run tetwear alone even if liggghts is installed")
    p.add_argument("--liggghts", default="liggghts", help="LIGGGHTS executable (default: liggghts on PATH)")
    p.add_argument("--keep", metavar="DIR", default=None,
                   help="write the inputs (and LIGGGHTS logs) into DIR and keep them (default: a temp dir)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.set_defaults(func=run)


# --- the bed -----------------------------------------------------------------------------------------

def bed_centres(n: int, seed: int = 1) -> np.ndarray:
    """(n, 3) centres: layers of PER_SIDE x PER_SIDE, centred on x = y = 0, z-major, jitter in x, y."""
    layers = math.ceil(n / PER_SIDE ** 2)
    axis = (np.arange(PER_SIDE) - 0.5 * (PER_SIDE - 1)) * SPACING_M
    z = FIRST_LAYER_Z_M + LAYER_M * np.arange(layers)
    zz, yy, xx = np.meshgrid(z, axis, axis, indexing="ij")
    pts = np.column_stack([xx.ravel(), yy.ravel(), zz.ravel()])[:n]
    jitter = np.random.default_rng(seed).uniform(-JITTER_M, JITTER_M, (n, 2))
    pts[:, :2] += jitter
    return pts


def floor_triangles(triangles: int) -> tuple[np.ndarray, np.ndarray]:
    """The plate [-1, 1]^2 at z = 0 as k x k squares of two triangles (2 k^2 = triangles), normals +z."""
    k = round(math.sqrt(triangles / 2))
    if 2 * k * k != triangles:
        raise ValueError(f"a floor of 2 k^2 triangles, not {triangles}")
    x = np.linspace(-HALF_WIDTH_M, HALF_WIDTH_M, k + 1)
    X, Y = np.meshgrid(x, x)
    v = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    i, j = np.meshgrid(np.arange(k), np.arange(k))
    a = (j * (k + 1) + i).ravel()
    b, c, d = a + 1, a + k + 2, a + k + 1
    t = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    return v, t


def write_ascii_stl(path: Path, v: np.ndarray, t: np.ndarray) -> None:
    """ASCII STL (both codes read it); corners counter-clockwise seen from +z, normal (0, 0, 1)."""
    lines = ["solid floor"]
    for tri in t:
        lines.append("  facet normal 0 0 1\n    outer loop")
        for k in tri:
            lines.append(f"      vertex {v[k, 0]:.17g} {v[k, 1]:.17g} {v[k, 2]:.17g}")
        lines.append("    endloop\n  endfacet")
    lines.append("endsolid floor\n")
    path.write_text("\n".join(lines))


def top_of_box(n: int) -> float:
    layers = math.ceil(n / PER_SIDE ** 2)
    return FIRST_LAYER_Z_M + LAYER_M * (layers - 1) + RADIUS_M + 0.2


# --- tetwear -----------------------------------------------------------------------------------------

def tetwear_scene(floor: str, n: int, spheres_csv: Path, stl: Path | None) -> dict:
    """The scene table of one case (written as TOML next to its spheres and floor)."""
    side = [{"type": "plane", "point_m": [s * HALF_WIDTH_M if a == ax else 0.0 for a in range(3)],
             "normal": [-s * 1.0 if a == ax else 0.0 for a in range(3)]}
            for ax in (0, 1) for s in (-1.0, 1.0)]
    floor_wall = ({"type": "plane", "point_m": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]} if stl is None
                  else {"type": "mesh", "file": stl.name})
    return {
        "name": f"peer_{floor}_{n}",
        "description": "bench peer: the bed also written as a LIGGGHTS input beside this file",
        "simulation": {"end_time_s": 1.0, "dt_s": DT_S, "gravity_m_s2": [0.0, 0.0, -GRAVITY], "skin_m": SKIN_M},
        "contact": {"model": "hertz_mindlin", "youngs_modulus_pa": YOUNGS_PA, "poisson_ratio": POISSON,
                    "restitution": RESTITUTION, "sliding_friction": FRICTION},
        "domain": {"box_m": [[-HALF_WIDTH_M, -HALF_WIDTH_M, -0.1], [HALF_WIDTH_M, HALF_WIDTH_M, top_of_box(n)]]},
        "particles": [{"type": "list", "file": spheres_csv.name, "density_kg_m3": DENSITY}],
        "walls": [floor_wall] + side,
        "output": {"vtu": False},
    }


def bed_figures_tetwear(sim) -> dict:
    p = sim.particles
    z = np.asarray(p.position)[:, 2]
    v = np.asarray(p.velocity)
    m = np.asarray(p.mass)
    return {"mean_z_m": float(z.mean()), "top_z_m": float(z.max()),
            "kinetic_energy_j": float(0.5 * (m * (v * v).sum(axis=1)).sum()),
            "contacts": int(sim.stats().particle_contacts), "spheres": int(len(z))}


def run_tetwear(scene_file: Path, threads: int, settle: int, block_steps: int, blocks: int) -> dict:
    from tetwear.model.scene import Scene
    model = Scene.from_toml(scene_file).build(threads=threads)
    model.run_steps(settle)
    bed = bed_figures_tetwear(model)
    # One thread: the engine steps in the calling thread, whose CPU time leaves out numpy's idle
    # BLAS threads; more threads: the process's.
    clock = time.thread_time if threads == 1 else time.process_time
    timed = []
    for _ in range(blocks):
        t0, c0 = time.perf_counter(), clock()
        model.run_steps(block_steps)
        timed.append((time.perf_counter() - t0, clock() - c0))
    return {"blocks": timed, "bed": bed, "spheres": bed["spheres"], "block_steps": block_steps}


# --- LIGGGHTS ----------------------------------------------------------------------------------------

def write_liggghts_data(path: Path, centres: np.ndarray, top: float) -> None:
    """A read_data file of atom_style granular: id type diameter density x y z."""
    lines = ["spheres of bench peer", "", f"{len(centres)} atoms", "1 atom types", "",
             f"{-HALF_WIDTH_M - 0.05:.6g} {HALF_WIDTH_M + 0.05:.6g} xlo xhi",
             f"{-HALF_WIDTH_M - 0.05:.6g} {HALF_WIDTH_M + 0.05:.6g} ylo yhi",
             f"-0.1 {top:.6g} zlo zhi", "", "Atoms", ""]
    for i, (x, y, z) in enumerate(centres, 1):
        lines.append(f"{i} 1 {2 * RADIUS_M:.17g} {DENSITY:.17g} {x:.17g} {y:.17g} {z:.17g}")
    path.write_text("\n".join(lines) + "\n")


def liggghts_script(data_file: str, stl: str | None, settle: int, block_steps: int, blocks: int) -> str:
    """The LIGGGHTS input of one case. The floor and the four side planes use the particles' material
    (type 1). Every run prints thermo once at its end: after settling, the bed's figures; the Loop
    times of the runs after it are the timed blocks."""
    timed = "".join(f"run             {block_steps}\nshell           sleep {PAUSE_S}\n" for _ in range(blocks))
    floor = (f"fix floor all wall/gran model hertz tangential history primitive type 1 zplane 0.0"
             if stl is None else
             f"fix floormesh all mesh/surface file {stl} type 1\n"
             f"fix floor all wall/gran model hertz tangential history mesh n_meshes 1 meshes floormesh")
    return f"""# bench peer (tetwear): the bed of tetwear's scene of the same case, in LIGGGHTS
atom_style      granular
atom_modify     map array
boundary        f f f
newton          off
communicate     single vel yes
units           si
processors      * * 1
read_data       {data_file}
neighbor        {SKIN_M} bin
neigh_modify    delay 0
fix m1 all property/global youngsModulus peratomtype {YOUNGS_PA}
fix m2 all property/global poissonsRatio peratomtype {POISSON}
fix m3 all property/global coefficientRestitution peratomtypepair 1 {RESTITUTION}
fix m4 all property/global coefficientFriction peratomtypepair 1 {FRICTION}
pair_style      gran model hertz tangential history
pair_coeff      * *
timestep        {DT_S}
fix gravi all gravity {GRAVITY} vector 0.0 0.0 -1.0
{floor}
fix xlo all wall/gran model hertz tangential history primitive type 1 xplane {-HALF_WIDTH_M}
fix xhi all wall/gran model hertz tangential history primitive type 1 xplane {HALF_WIDTH_M}
fix ylo all wall/gran model hertz tangential history primitive type 1 yplane {-HALF_WIDTH_M}
fix yhi all wall/gran model hertz tangential history primitive type 1 yplane {HALF_WIDTH_M}
fix integr all nve/sphere
compute zmean all reduce ave z
compute ztop all reduce max z
compute nc all contact/atom
compute ncsum all reduce sum c_nc
thermo_style    custom step atoms ke c_zmean c_ztop c_ncsum
thermo_modify   norm no lost ignore flush yes
thermo          {max(settle, 1)}
run             {settle}
shell           sleep {PAUSE_S}
thermo          {max(block_steps, 1)}
{timed}"""


_THERMO_HEAD = re.compile(r"^\s*Step\s+Atoms\s+KinEng\s+(c_)?zmean\s+(c_)?ztop\s+(c_)?ncsum\s*$")


def parse_liggghts(text: str) -> dict:
    """Loop times and the thermo row at the end of each run."""
    loops = [(float(m.group(1)), int(m.group(2)), int(m.group(3)), int(m.group(4))) for m in _LOOP.finditer(text)]
    rows, lines = [], text.splitlines()
    for i, line in enumerate(lines):
        if _THERMO_HEAD.match(line):
            last = None
            for row in lines[i + 1:]:
                parts = row.split()
                if len(parts) != 6 or not parts[0].isdigit():
                    break
                last = parts
            rows.append(last)
    return {"loops": loops, "rows": rows}


def _cpu_seconds(pid: int) -> float:
    """CPU time a running process has had so far (Linux /proc/PID/schedstat, nanoseconds)."""
    return int(Path(f"/proc/{pid}/schedstat").read_text().split()[0]) * 1e-9


PAUSE_S = 0.3   # the script sleeps this long after each run, while the bench reads its CPU time


def run_liggghts(exe: str, script: Path, procs: int, settle: int, block_steps: int, blocks: int) -> dict:
    """Runs one case. One process: the CPU time of a timed block is the process's CPU time when the
    block's last thermo row reached the log minus that when the previous run's did (thermo_modify
    flush yes; the script sleeps PAUSE_S after each run, so the bench, polling every 5 ms, reads it
    while the process is idle). Two processes: elapsed time only (LIGGGHTS' Loop time)."""
    log = script.parent / f"log_{script.stem}_np{procs}.liggghts"
    log.unlink(missing_ok=True)
    cmd = [exe, "-in", script.name, "-log", log.name, "-echo", "none"]
    if procs > 1:
        mpirun = shutil.which("mpirun")
        if mpirun is None:
            raise RuntimeError("mpirun not found (Debian: apt-get install openmpi-bin)")
        extra = ["--allow-run-as-root"] if os.geteuid() == 0 else []
        cmd = [mpirun, *extra, "--oversubscribe", "-np", str(procs), *cmd]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    screen = script.parent / f"screen_{script.stem}_np{procs}.txt"
    marks = [re.compile(rf"^\s*{settle + b * block_steps}\s+\d+\s", re.M) for b in range(blocks + 1)]
    cpu_marks: list[float] = []
    with open(screen, "w") as out:
        proc = subprocess.Popen(cmd, cwd=script.parent, stdout=out, stderr=subprocess.STDOUT, env=env)
        while proc.poll() is None:
            if procs == 1 and len(cpu_marks) < len(marks):
                try:
                    if marks[len(cpu_marks)].search(log.read_text(errors="replace")):
                        cpu_marks.append(_cpu_seconds(proc.pid))
                except OSError:
                    pass
            time.sleep(0.005)
    text = screen.read_text(errors="replace")
    parsed = parse_liggghts(text)
    if proc.returncode != 0 or len(parsed["loops"]) < 1 + blocks or parsed["rows"][0] is None:
        tail = "\n".join(text.splitlines()[-15:])
        raise RuntimeError(f"liggghts failed on {script} (exit {proc.returncode}):\n{tail}")
    loops = parsed["loops"][1:1 + blocks]
    atoms = loops[0][3]
    if len(cpu_marks) == len(marks):
        cpu = [b - a for a, b in zip(cpu_marks, cpu_marks[1:])]
    else:
        cpu = [None] * blocks
    row = parsed["rows"][0]   # thermo at the end of the settling run
    bed = {"mean_z_m": float(row[3]), "top_z_m": float(row[4]), "kinetic_energy_j": float(row[2]),
           "contacts": int(round(float(row[5]) / 2)), "spheres": int(row[1])}   # contact/atom counts each pair twice
    return {"blocks": [(loop[0], c) for loop, c in zip(loops, cpu)], "bed": bed, "spheres": atoms,
            "block_steps": loops[0][2]}


# --- the bench ---------------------------------------------------------------------------------------

def case_names(sizes) -> list[str]:
    names = [f"{floor}_{n}" for n in sizes for floor in FLOORS]
    two = TWO_CORE_CASE.rsplit("_", 1)
    if int(two[1]) in sizes:
        names.append("two_" + TWO_CORE_CASE)
    return names


def parse_case(name: str) -> tuple[str, int, int]:
    """(floor, spheres, cores) of a case name such as stl2048_10240 or two_stl2048_10240."""
    cores = 1
    if name.startswith("two_"):
        cores, name = 2, name[4:]
    floor, _, n = name.rpartition("_")
    if floor not in FLOORS or not n.isdigit() or int(n) < 1:
        raise ValueError(name)
    return floor, int(n), cores


def prepare(folder: Path, cases: list[str], settle: int, block_steps: int, blocks: int = 1) -> dict:
    """Writes every case's inputs; returns {case: (tetwear scene file, LIGGGHTS script)}."""
    from tetwear.model.tomlwrite import dumps
    files, stls, beds = {}, {}, {}
    for name in cases:
        floor, n, _ = parse_case(name)
        if n not in beds:
            centres = bed_centres(n)
            csv = folder / f"spheres_{n}.csv"
            np.savetxt(csv, np.column_stack([centres, np.full(n, RADIUS_M)]), fmt="%.17g", header="x y z r")
            write_liggghts_data(folder / f"spheres_{n}.data", centres, top_of_box(n))
            beds[n] = csv
        stl = None
        if FLOORS[floor]:
            if floor not in stls:
                stls[floor] = folder / f"floor_{FLOORS[floor]}.stl"
                write_ascii_stl(stls[floor], *floor_triangles(FLOORS[floor]))
            stl = stls[floor]
        scene = folder / f"scene_{floor}_{n}.toml"
        scene.write_text(dumps(tetwear_scene(floor, n, beds[n], stl)))
        script = folder / f"in_{floor}_{n}.liggghts"
        script.write_text(liggghts_script(f"spheres_{n}.data", stl.name if stl else None, settle, block_steps, blocks))
        files[name] = (scene, script)
    return files


def run(args) -> int:
    try:
        sizes = [int(s) for s in args.spheres.split(",") if s.strip()]
        if not sizes or min(sizes) < 1:
            raise ValueError
    except ValueError:
        print(f"bench peer: --spheres: expected sphere counts >= 1 such as 2048,10240, got {args.spheres!r}",
              file=sys.stderr)
        return 2
    if args.settle_steps < 0 or args.steps < 1 or not 1 <= args.blocks <= args.steps:
        print("bench peer: --settle-steps >= 0, --steps >= 1 and 1 <= --blocks <= --steps expected", file=sys.stderr)
        return 2
    if args.rounds < 1:
        print(f"bench peer: --rounds: expected 1 or more rounds, got {args.rounds}", file=sys.stderr)
        return 2
    cases = [c.strip() for c in args.cases.split(",") if c.strip()] or case_names(sizes)
    for c in cases:
        try:
            parse_case(c)
        except ValueError:
            print(f"bench peer: --cases: unknown case {c!r}; expected <floor>_<spheres> or two_<floor>_<spheres> "
                  f"with floor one of {', '.join(FLOORS)}", file=sys.stderr)
            return 2
    exe = None if args.no_liggghts else shutil.which(args.liggghts)
    folder = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="tetwear_peer_"))
    folder.mkdir(parents=True, exist_ok=True)
    try:
        return _run(args, cases, exe, folder)
    except RuntimeError as e:   # LIGGGHTS or mpirun failed: say which case and how
        print(f"bench peer: {e}", file=sys.stderr)
        return 1
    finally:
        if not args.keep:
            shutil.rmtree(folder, ignore_errors=True)


def fastest_and_whole(work: float, times: list[float]) -> tuple[float, float]:
    """Rates of `work` per block: in the fastest block, and over all of them."""
    return work / min(times), work * len(times) / sum(times)


def _run(args, cases, exe, folder: Path) -> int:
    blocks, block_steps = args.blocks, args.steps // args.blocks   # timed: blocks x block_steps
    files = prepare(folder, cases, args.settle_steps, block_steps, blocks)
    results = {}
    for k, name in enumerate(cases):
        floor, n, cores = parse_case(name)
        scene, script = files[name]
        res = {}
        codes = ["tetwear", "liggghts"] if exe is not None else ["tetwear"]
        for round_ in range(args.rounds):
            for code in (codes if (k + round_) % 2 == 0 else codes[::-1]):
                if code == "tetwear":
                    r = run_tetwear(scene, cores, args.settle_steps, block_steps, blocks)
                else:
                    r = run_liggghts(exe, script, cores, args.settle_steps, block_steps, blocks)
                # Every round's blocks count; a round repeats the same run, so its bed is the same.
                if code in res:
                    res[code]["blocks"] += r["blocks"]
                else:
                    res[code] = r
        results[name] = res
        # Progress on stderr: a full run takes many minutes; stdout stays one table or one JSON object.
        done = ", ".join(f"{code} {sum(b[0] for b in r['blocks']):.3g} s" for code, r in res.items())
        print(f"bench peer: {name} done ({done} elapsed for the timed steps)", file=sys.stderr, flush=True)

    figures = {"liggghts_ran": exe is not None, "settle_steps": args.settle_steps, "timed_steps": blocks * block_steps,
               "timed_blocks": blocks, "rounds": args.rounds, "cpu_model": _cpu_model()}
    if exe is not None:
        figures["liggghts_version"] = _liggghts_version(exe)
    rows = []
    for name, res in results.items():
        floor, n, cores = parse_case(name)
        for r in res.values():
            work = r["spheres"] * r["block_steps"]
            seconds = [b[0] for b in r["blocks"]]
            cpu = [b[1] for b in r["blocks"]]
            r["rate_wall"], r["rate_wall_whole"] = fastest_and_whole(work, seconds)
            # One core: CPU time of the process (robust on a shared machine); two: elapsed time.
            by_cpu = cores == 1 and all(c for c in cpu)
            r["rate"], r["rate_whole"] = fastest_and_whole(work, cpu) if by_cpu else (r["rate_wall"], r["rate_wall_whole"])
        clock = "cpu" if cores == 1 else "wall"
        t = res["tetwear"]
        figures[f"tetwear_particle_steps_per_s_{name}"] = t["rate"]
        figures[f"tetwear_particle_steps_per_s_wall_{name}"] = t["rate_wall"]
        figures[f"tetwear_particle_steps_per_s_whole_{name}"] = t["rate_whole"]
        figures[f"tetwear_ms_per_step_{clock}_{name}"] = 1e3 * t["spheres"] / t["rate"]
        for code, r in res.items():   # blocks over all rounds, of which the fastest counts
            figures[f"{code}_blocks_{name}"] = len(r["blocks"])
        label = f"{floor}, {n} spheres, " + ("2 threads / 2 procs" if cores == 2 else "1 core")
        if "liggghts" in res:
            lg = res["liggghts"]
            if lg["spheres"] != t["spheres"]:
                raise RuntimeError(f"case {name}: LIGGGHTS kept {lg['spheres']} spheres, tetwear {t['spheres']}")
            figures[f"liggghts_particle_steps_per_s_{name}"] = lg["rate"]
            figures[f"liggghts_particle_steps_per_s_wall_{name}"] = lg["rate_wall"]
            figures[f"liggghts_particle_steps_per_s_whole_{name}"] = lg["rate_whole"]
            figures[f"liggghts_ms_per_step_{clock}_{name}"] = 1e3 * lg["spheres"] / lg["rate"]
            figures[f"ratio_tetwear_over_liggghts_{name}"] = t["rate"] / lg["rate"]
            figures[f"ratio_tetwear_over_liggghts_wall_{name}"] = t["rate_wall"] / lg["rate_wall"]
            figures[f"ratio_tetwear_over_liggghts_whole_{name}"] = t["rate_whole"] / lg["rate_whole"]
            rows.append((label, t["rate"], f"particle-steps/s ({clock}) tetwear; LIGGGHTS {lg['rate']:.3e}; "
                         f"ratio {t['rate'] / lg['rate']:.2f} (wall clock {t['rate_wall'] / lg['rate_wall']:.2f}; "
                         f"whole runs {t['rate_whole'] / lg['rate_whole']:.2f})"))
        else:
            rows.append((label, t["rate"], f"particle-steps/s ({clock}) tetwear"))
        for code, r in res.items():
            for key, value in r["bed"].items():
                figures[f"{code}_settled_{key}_{name}"] = value
        a = res["tetwear"]["bed"]
        if "liggghts" in res:
            b = res["liggghts"]["bed"]
            figures[f"ratio_settled_mean_z_tetwear_over_liggghts_{name}"] = a["mean_z_m"] / b["mean_z_m"]
            if b["contacts"]:
                figures[f"ratio_settled_contacts_tetwear_over_liggghts_{name}"] = a["contacts"] / b["contacts"]
            rows.append(("  settled: mean z", a["mean_z_m"],
                         f"m tetwear, {b['mean_z_m']:.4g} LIGGGHTS; top {a['top_z_m']:.4g} / {b['top_z_m']:.4g} m; "
                         f"contacts {a['contacts']} / {b['contacts']}; KE {a['kinetic_energy_j']:.3g} / "
                         f"{b['kinetic_energy_j']:.3g} J"))
        else:
            rows.append(("  settled: mean z", a["mean_z_m"],
                         f"m; top {a['top_z_m']:.4g} m; contacts {a['contacts']}; KE {a['kinetic_energy_j']:.3g} J"))
    _derived(results, figures, rows)
    if exe is not None:
        title = "bench peer: tetwear and LIGGGHTS on the same bed, interleaved"
    elif args.no_liggghts:
        title = "bench peer: LIGGGHTS not run (--no-liggghts): tetwear alone"
    else:
        title = f"bench peer: LIGGGHTS not found ({args.liggghts} not on PATH): tetwear alone"
    rounds = f", {args.rounds} rounds" if args.rounds > 1 else ""
    title += (f"; {args.settle_steps} steps settled, {blocks} x {block_steps} timed{rounds} (rates: each code's "
              f"fastest block)")
    report(title, rows, figures, args.json)
    return 0


def _derived(results, figures, rows) -> None:
    """Floor cost (STL over plane) and two-core speed-ups, where both cases ran."""
    for name in results:
        floor, n, cores = parse_case(name)
        plane = f"plane_{n}"
        if cores == 1 and floor != "plane" and plane in results:
            r = results[plane]["tetwear"]["rate"] / results[name]["tetwear"]["rate"]
            figures[f"ratio_tetwear_cost_{floor}_over_plane_{n}"] = r
            rows.append((f"tetwear cost {floor} / plane, {n}", r, "x"))
        if cores == 2 and f"{floor}_{n}" in results:
            one = results[f"{floor}_{n}"]
            for code in ("tetwear", "liggghts"):
                if code in one and code in results[name]:
                    s = results[name][code]["rate_wall"] / one[code]["rate_wall"]   # elapsed time, both
                    figures[f"ratio_{code}_two_over_one_core_{floor}_{n}"] = s
                    rows.append((f"{code} 2 cores / 1 core, {floor}, {n}", s, "x"))


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


def _liggghts_version(exe: str) -> str:
    """LIGGGHTS prints its version when it starts; an empty input makes it start and stop."""
    try:
        out = subprocess.run([exe, "-log", "none"], input="", capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"
    m = re.search(r"LIGGGHTS[^\n]*\(([^)]*)\)", out.stdout) or re.search(r"LIGGGHTS[^\n]*", out.stdout)
    return m.group(0).strip() if m else "unknown"
