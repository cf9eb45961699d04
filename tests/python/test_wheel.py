"""The package installs with pip through scikit-build-core (issue 2, item 1): the wheel built from
this source tree holds the extension and the package data, and, installed on its own (none of the
development paths on sys.path), imports, runs a simulation with numpy views of the particle arrays,
and answers its command line."""
from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_wheel_builds_installs_and_runs(tmp_path):
    # --no-build-isolation: the build requirements (scikit-build-core, nanobind) are those of the
    # environment the tests run in, so the test needs no network.
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-build-isolation", "--no-deps", "-q",
                    "-w", str(tmp_path / "dist"), str(ROOT)], check=True, cwd=tmp_path)
    wheels = list((tmp_path / "dist").glob("tetwear-*.whl"))
    assert len(wheels) == 1
    names = zipfile.ZipFile(wheels[0]).namelist()
    assert any(n.startswith("tetwear/_core.") and n.endswith(".so") for n in names)
    for member in ("tetwear/cli/__init__.py", "tetwear/model/scene.py", "tetwear/scenes/demo.toml", "tetwear/scenes/demo_plate.geo"):
        assert member in names, member
    assert any(n.endswith("entry_points.txt") for n in names)

    site = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site),
                    str(wheels[0])], check=True)
    # -S: no site module, so no .pth file puts the source tree or the development build on the
    # path; numpy and the other dependencies come from this environment's site-packages.
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(site), sysconfig.get_paths()["purelib"]]))
    probe = (
        "import tetwear, tetwear._core as c, numpy as np\n"
        f"assert tetwear.__file__.startswith({str(site)!r}), tetwear.__file__\n"
        "p = c.SimulationParams(); p.dt_s = 1e-5\n"
        "sim = c.Simulation(p)\n"
        "sim.add_wall(c.HalfSpaceWall([((0, 0, 1), 0.0)]))\n"
        "sim.add_particle((0.0, 0.0, 0.02), 0.005, 2500.0)\n"
        "sim.run_steps(1000)\n"
        "z = np.asarray(sim.particles.position)[0, 2]\n"
        "assert abs(z - (0.02 - 0.5 * 9.81 * 0.01 ** 2)) < 1e-6, z  # free fall for 0.01 s\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-S", "-c", probe], env=env, cwd=tmp_path, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"
    cli = subprocess.run([sys.executable, "-S", "-m", "tetwear.cli", "--help"], env=env, cwd=tmp_path,
                         capture_output=True, text=True)
    assert cli.returncode == 0, cli.stderr
    assert "bench" in cli.stdout
