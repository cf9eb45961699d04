"""The built-in demo is the product in one command: a thin tetrahedral sheet wears through under a
particle stream. Checks that it runs, opens a hole near where the stream hits (the sheet's centre,
within the stream's footprint), conserves debris, and writes its series and pictures.

It runs the README's demo command exactly as printed (`./bootstrap.sh demo`, in the repository, in a
subprocess: the set-up is idempotent, so on a built tree it goes straight to `tetwear demo`, which
writes runs/demo)."""
import csv
import subprocess
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def test_demo_wears_a_hole_through_the_sheet():
    out = ROOT / "runs" / "demo"
    r = subprocess.run(["./bootstrap.sh", "demo"], cwd=ROOT, capture_output=True, text=True, timeout=1800)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    rows = list(csv.DictReader(open(out / "stats.csv")))
    last = rows[-1]
    assert int(last["holes"]) >= 1
    # Debris balance: every cubic metre of debris is accounted for. The residual
    # is rounding of sums of ~1e-9 m^3 terms: 1e-12 relative.
    total = float(last["debris_received_m3"])
    assert total > 0
    assert abs(float(last["balance_residual_m3"])) <= 1e-12 * total
    log = (out / "run.log").read_text()
    first = next(line for line in log.splitlines() if "through-hole" in line)
    # "... opened at body (x, y, z) m": the stream's footprint is the 16 mm insertion box plus the
    # spread of bouncing spheres; the hole must open within 15 mm of the centre line.
    xyz = np.array([float(v) for v in first.split("(")[1].split(")")[0].split(",")])
    assert np.hypot(xyz[0], xyz[1]) < 0.015
    for name in ("particles.pvd", "wall0.pvd", "wall0_volume.pvd", "wall0_worn.png", "removed_volume.png"):
        assert (out / name).exists(), name
