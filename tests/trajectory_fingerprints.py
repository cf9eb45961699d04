"""Bitwise fingerprints of the reference trajectories, to check that a change which should not alter
results (a restructuring, a refactor) leaves every trajectory and worn surface bit for bit as it was.

    .venv/bin/python tests/trajectory_fingerprints.py --out before.json     # on the old code
    .venv/bin/python tests/trajectory_fingerprints.py --compare before.json # on the new code

Each case builds a shipped scene, steps it, and hashes (SHA-256) at several points along the way:
every particle array the engine integrates (position, velocity, angular velocity, radius, id) and
every wall's exposed surface (vertex coordinates and triangles), plus the total debris. The bytes
are compared, not rounded values, so one flipped bit anywhere shows. Bits depend on the compiler
and the CPU (FMA, -march=native): compare fingerprints made on one machine with one toolchain.
This is a developer's tool, not a test: a fingerprint file is valid for one build only.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

# (case name, scene file, overrides, steps per checkpoint, checkpoints, threads)
CASES = [
    ("demo_removal", "python/tetwear/scenes/demo.toml", {}, 25000, 8, 1),     # to its end: the hole
    ("demo_collapse", "python/tetwear/scenes/demo.toml", {"walls[0].mode": "collapse"}, 25000, 5, 1),
    ("demo_removal_2threads", "python/tetwear/scenes/demo.toml", {}, 25000, 2, 2),
    ("screen_surface", "meshes/screen/screen_surface.toml", {"wear.acceleration": 1e5}, 3000, 4, 1),
    ("screen_tet", "meshes/screen/screen_tet.toml", {"wear.acceleration": 1e5}, 3000, 4, 1),
    ("sliding_sphere", "meshes/sweeps/sliding_sphere.toml", {}, 20000, 5, 1),   # 5 strokes, a = 1
    ("thin_plate_hole_a20", "meshes/sweeps/thin_plate_hole.toml", {"wear.acceleration": 20.0}, 5000, 6, 1),
    ("thin_plate_collapse_a20", "meshes/sweeps/thin_plate_hole.toml",
     {"wear.acceleration": 20.0, "walls[0].mode": "collapse"}, 5000, 4, 1),
    ("bar_compare", "meshes/compare/bar_compare.toml", {}, 2000, 3, 1),
    ("plate_compare", "meshes/compare/plate_compare.toml", {}, 2000, 3, 1),
    # `tetwear bench peer`'s bed on its 2,048-triangle STL floor (written by the bench into a
    # temporary folder), falling and settling: contacts crossing triangles and the floor's rim.
    ("peer_stl2048_2048", "bench peer:stl2048_2048", {}, 4000, 5, 1),
    ("peer_stl2048_2048_2threads", "bench peer:stl2048_2048", {}, 4000, 3, 2),
]


def state_digest(model) -> str:
    h = hashlib.sha256()
    p = model.sim.particles
    for name in ("position", "velocity", "omega", "radius", "id"):
        h.update(np.ascontiguousarray(getattr(p, name)).tobytes())
    for w in model.walls:
        surf = w.surface()
        for part in (surf if isinstance(surf, (tuple, list)) else [surf]):
            h.update(np.ascontiguousarray(part).tobytes())
    h.update(np.float64(model.sim.total_debris).tobytes())
    return h.hexdigest()[:24]


def scene_path(scene_file: str, folder: Path) -> Path:
    """A shipped scene's path, or ("bench peer:<case>") the scene `tetwear bench peer` writes."""
    if scene_file.startswith("bench peer:"):
        from tetwear.experiments.bench.peer import prepare
        case = scene_file.split(":", 1)[1]
        return prepare(folder, [case], settle=0, block_steps=0)[case][0]
    return ROOT / scene_file


def run_case(name, scene_file, overrides, steps, checkpoints, threads) -> list[str]:
    import tempfile
    from tetwear.model.scene import Scene
    with tempfile.TemporaryDirectory() as folder:
        scene = Scene.from_toml(scene_path(scene_file, Path(folder)))
        if overrides:
            scene = scene.with_overrides(overrides)
        model = scene.build(threads=threads)
    digests = []
    for _ in range(checkpoints):
        model.run_steps(steps)
        digests.append(f"{int(model.sim.step_count)}:{len(model.sim.particles)}:{state_digest(model)}")
    return digests


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="write the fingerprints to this JSON file")
    ap.add_argument("--compare", help="compare with the fingerprints in this JSON file")
    ap.add_argument("--only", help="comma-separated case names")
    args = ap.parse_args()
    only = set(args.only.split(",")) if args.only else None
    result = {}
    for case in CASES:
        if only and case[0] not in only:
            continue
        result[case[0]] = run_case(*case)
        print(case[0], " ".join(result[case[0]]), flush=True)
    if args.out:
        Path(args.out).write_text(json.dumps(result, indent=1) + "\n")
    if args.compare:
        ref = json.loads(Path(args.compare).read_text())
        bad = [k for k in result if ref.get(k) != result[k]]
        for k in bad:
            print(f"DIFFERS {k}: {ref.get(k)} -> {result[k]}")
        print(f"{len(result) - len(bad)} of {len(result)} cases bit for bit equal")
        return 1 if bad else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
