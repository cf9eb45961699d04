"""Smoke test of `tetwear bench peer` through the installed CLI, on a tiny bed: the JSON names its
figures, the LIGGGHTS input the bench writes is the bed of the tetwear scene beside it, and (with
liggghts installed) both codes ran the same bed; without it, the output says tetwear ran alone.

The bed falls freely for the few steps run here (the first layer starts 5 mm above the floor), so
both codes' mean height and kinetic energy have an exact value: velocity Verlet integrates constant
gravity exactly, so they must agree with z0 - g t^2 / 2 and M (g t)^2 / 2 to rounding (tetwear) and
to the 8 significant digits LIGGGHTS prints (relative 1e-6)."""
import json
import math
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("tetwear._core")

from tetwear.experiments.bench import peer  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SPHERES, SETTLE, STEPS, BLOCKS = 300, 300, 60, 3
CASES = f"plane_{SPHERES},stl2048_{SPHERES}"


def tetwear_cli() -> str:
    exe = Path(sys.executable).with_name("tetwear")
    return str(exe) if exe.exists() else str(ROOT / ".venv" / "bin" / "tetwear")


def run_peer(tmp_path, *extra) -> subprocess.CompletedProcess:
    cmd = [tetwear_cli(), "bench", "peer", "--spheres", str(SPHERES), "--settle-steps", str(SETTLE),
           "--steps", str(STEPS), "--blocks", str(BLOCKS), "--cases", CASES, "--keep", str(tmp_path / "inputs"), *extra]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out


def free_fall():
    t = SETTLE * peer.DT_S
    z0 = peer.bed_centres(SPHERES)[:, 2].mean()
    mass = 4.0 / 3.0 * math.pi * peer.RADIUS_M ** 3 * peer.DENSITY
    return z0 - 0.5 * peer.GRAVITY * t * t, 0.5 * SPHERES * mass * (peer.GRAVITY * t) ** 2


@pytest.fixture(scope="module")
def json_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("peer")
    out = run_peer(tmp, "--json")
    return json.loads(out.stdout), tmp / "inputs"


def test_json_names_each_figure_with_its_unit(json_run):
    fig, _ = json_run
    for case in CASES.split(","):
        assert fig[f"tetwear_particle_steps_per_s_{case}"] > 0
        assert fig[f"tetwear_settled_spheres_{case}"] == SPHERES
    assert fig["ratio_tetwear_cost_stl2048_over_plane_300"] > 0
    assert fig["settle_steps"] == SETTLE and fig["timed_steps"] == STEPS and fig["timed_blocks"] == BLOCKS
    for case in CASES.split(","):   # the fastest block's rate, at least the whole run's
        assert fig[f"tetwear_particle_steps_per_s_{case}"] >= fig[f"tetwear_particle_steps_per_s_whole_{case}"] > 0
    if fig["liggghts_ran"]:
        for case in CASES.split(","):
            assert fig[f"liggghts_particle_steps_per_s_{case}"] > 0
            assert fig[f"ratio_tetwear_over_liggghts_{case}"] == pytest.approx(
                fig[f"tetwear_particle_steps_per_s_{case}"] / fig[f"liggghts_particle_steps_per_s_{case}"])
            assert fig[f"liggghts_particle_steps_per_s_{case}"] >= fig[f"liggghts_particle_steps_per_s_whole_{case}"] > 0
    else:
        assert not any(k.startswith(("liggghts_particle", "ratio_tetwear_over")) for k in fig)


def test_both_codes_ran_the_same_falling_bed(json_run):
    fig, _ = json_run
    z, ke = free_fall()
    codes = ["tetwear"] + (["liggghts"] if fig["liggghts_ran"] else [])
    assert shutil.which("liggghts") is None or fig["liggghts_ran"]
    for code in codes:
        for case in CASES.split(","):
            assert fig[f"{code}_settled_mean_z_m_{case}"] == pytest.approx(z, rel=1e-6), (code, case)
            assert fig[f"{code}_settled_kinetic_energy_j_{case}"] == pytest.approx(ke, rel=1e-6), (code, case)
            assert fig[f"{code}_settled_contacts_{case}"] == 0   # 4 mm jitter leaves 2 mm gaps


def test_the_liggghts_input_is_the_tetwear_scene(json_run):
    _, folder = json_run
    script = (folder / f"in_stl2048_{SPHERES}.liggghts").read_text()
    lines = [ln.split() for ln in script.splitlines() if ln.strip() and not ln.startswith("#")]
    first = [ln[0] for ln in lines]
    # LIGGGHTS wants the atom style before the box, the materials before the pair style, the mesh
    # fix before the wall that uses it, and the runs last.
    for a, b in [("atom_style", "read_data"), ("read_data", "pair_style"), ("pair_style", "run")]:
        assert first.index(a) < first.index(b), (a, b)
    fixes = {ln[1]: ln[3:] for ln in lines if ln[0] == "fix"}   # fix ID group style args...
    assert fixes["m1"] == ["property/global", "youngsModulus", "peratomtype", repr(peer.YOUNGS_PA)]
    assert fixes["m2"][-1] == repr(peer.POISSON) and fixes["m3"][-1] == repr(peer.RESTITUTION)
    assert fixes["m4"][-1] == repr(peer.FRICTION)
    assert fixes["floormesh"][:3] == ["mesh/surface", "file", "floor_2048.stl"]
    assert fixes["floor"] == ["wall/gran", "model", "hertz", "tangential", "history", "mesh", "n_meshes", "1", "meshes",
                              "floormesh"]
    assert [fixes[k][-2:] for k in ("xlo", "xhi", "ylo", "yhi")] == [["xplane", "-1.0"], ["xplane", "1.0"],
                                                                      ["yplane", "-1.0"], ["yplane", "1.0"]]
    assert fixes["gravi"] == ["gravity", repr(peer.GRAVITY), "vector", "0.0", "0.0", "-1.0"]
    assert fixes["integr"] == ["nve/sphere"]
    pair = next(ln for ln in lines if ln[0] == "pair_style")
    assert pair[1:] == ["gran", "model", "hertz", "tangential", "history"]
    assert [ln[1] for ln in lines if ln[0] == "run"] == [str(SETTLE)] + [str(STEPS // BLOCKS)] * BLOCKS
    assert float(next(ln for ln in lines if ln[0] == "timestep")[1]) == peer.DT_S
    assert float(next(ln for ln in lines if ln[0] == "neighbor")[1]) == peer.SKIN_M
    # The data file holds the same centres as the tetwear scene's sphere file.
    data = (folder / f"spheres_{SPHERES}.data").read_text().splitlines()
    assert f"{SPHERES} atoms" in data
    atoms = np.array([[float(v) for v in ln.split()] for ln in data[data.index("Atoms") + 2:] if ln.strip()])
    csv = np.loadtxt(folder / f"spheres_{SPHERES}.csv")
    assert atoms.shape == (SPHERES, 7) and np.array_equal(atoms[:, 4:], csv[:, :3])
    assert np.all(atoms[:, 2] == 2 * peer.RADIUS_M) and np.all(csv[:, 3] == peer.RADIUS_M)
    assert len(re.findall(r"^\s*facet normal 0 0 1$", (folder / "floor_2048.stl").read_text(), re.M)) == 2048


def test_without_liggghts_it_says_so(tmp_path):
    if shutil.which("liggghts") is None:
        out = run_peer(tmp_path, "--cases", f"plane_{SPHERES}")
        assert "LIGGGHTS not found" in out.stdout
    else:
        out = run_peer(tmp_path, "--no-liggghts", "--cases", f"plane_{SPHERES}")
        assert "LIGGGHTS not run (--no-liggghts)" in out.stdout
    assert "tetwear alone" in out.stdout and "particle-steps/s" in out.stdout


def test_rounds_repeat_each_case_in_both_codes(tmp_path):
    # Two rounds of one case: both codes' blocks of both rounds count (the fastest one at least the
    # whole runs' mean), one progress line per case, and the figures say how many rounds ran.
    cmd = [tetwear_cli(), "bench", "peer", "--spheres", str(SPHERES), "--settle-steps", str(SETTLE), "--steps",
           str(STEPS), "--blocks", str(BLOCKS), "--cases", f"plane_{SPHERES}", "--rounds", "2", "--json"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    fig = json.loads(out.stdout)
    assert fig["rounds"] == 2 and fig["timed_blocks"] == BLOCKS
    case = f"plane_{SPHERES}"
    assert fig[f"tetwear_particle_steps_per_s_{case}"] >= fig[f"tetwear_particle_steps_per_s_whole_{case}"] > 0
    assert out.stderr.count(f"{case} done") == 1
    assert fig[f"tetwear_blocks_{case}"] == 2 * BLOCKS
    if fig["liggghts_ran"]:
        assert fig[f"liggghts_blocks_{case}"] == 2 * BLOCKS


def test_bad_rounds_exit_2(tmp_path):
    out = subprocess.run([tetwear_cli(), "bench", "peer", "--rounds", "0"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "--rounds" in out.stderr


def test_bad_blocks_exit_2(tmp_path):
    out = subprocess.run([tetwear_cli(), "bench", "peer", "--steps", "10", "--blocks", "11"], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 2 and "--blocks" in out.stderr


def test_bad_case_exits_2(tmp_path):
    out = subprocess.run([tetwear_cli(), "bench", "peer", "--cases", "cobbles_2048"], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 2 and "--cases" in out.stderr
