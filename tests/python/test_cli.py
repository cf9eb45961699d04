"""The tetwear command: a bad scene exits with status 2, prints one line naming the file, the key
and what was expected, and writes nothing; check, run, demo and the sub-command registry."""
import os
import subprocess
from pathlib import Path

import pytest

from tetwear.cli import build_parser, main

GOOD = """
[simulation]
end_time_s = 0.004

[contact]
collision_time_s = 1e-3

[[particles]]
type = "lattice"
box_m = [[0.0, 0.0, 0.0], [0.04, 0.04, 0.04]]
radius_m = 0.005
density_kg_m3 = 1000.0

[[walls]]
type = "plane"
normal = [0.0, 0.0, 1.0]

[output]
interval_s = 0.001
"""

# (edit of GOOD, key the message must name, words of what was expected)
BAD = {
    "unknown key": (("normal = [0.0, 0.0, 1.0]", "normal = [0.0, 0.0, 1.0]\nnormals = 1"),
                    "walls[0].normals", "expected one of the keys"),
    "missing field": (("end_time_s = 0.004", ""), "simulation.end_time_s", "expected a number > 0"),
    "wrong type": (("radius_m = 0.005", 'radius_m = "5 mm"'), "particles[0].radius_m", "expected a number > 0"),
    "out of range": (("interval_s = 0.001", "interval_s = -1.0"), "output.interval_s", "expected a number > 0"),
    "bad choice": (('type = "plane"', 'type = "plain"'), "walls[0].type", 'did you mean "plane"?'),
    "toml syntax": (("[output]", "[output"), "(syntax)", "expected valid TOML"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scene_exits_2_names_key_and_writes_nothing(case, tmp_path, capsys):
    (old, new), key, expected = BAD[case]
    assert old in GOOD
    scene = tmp_path / "bad.toml"
    scene.write_text(GOOD.replace(old, new, 1))
    out = tmp_path / "out"
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.startswith(f"tetwear: error: {scene}: {key}: ") and expected in err
    assert not out.exists()
    assert main(["check", str(scene)]) == 2


def test_missing_scene_file_exits_2(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "nope.toml: file: expected an existing scene file" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_bad_arguments_exit_2(tmp_path, capsys):
    scene = tmp_path / "s.toml"
    scene.write_text(GOOD)
    assert main(["run", str(scene), "--threads", "0"]) == 2
    assert main(["run", str(scene), "--until", "-1"]) == 2
    assert main(["frobnicate"]) == 2
    assert main([]) == 2
    capsys.readouterr()


def test_check_prints_a_summary(tmp_path, capsys):
    scene = tmp_path / "s.toml"
    scene.write_text(GOOD)
    assert main(["check", str(scene)]) == 0
    text = capsys.readouterr().out
    assert "dt 2e-05 s, 200 steps" in text and "walls[0]: plane" in text and text.strip().endswith("ok")
    assert main(["check", "--reference"]) == 0
    assert "| `end_time_s` |" in capsys.readouterr().out


def test_check_build_builds_without_writing(tmp_path, capsys):
    pytest.importorskip("tetwear._core")
    scene = tmp_path / "s.toml"
    scene.write_text(GOOD)
    assert main(["check", str(scene), "--build"]) == 0
    assert "built: 64 particles placed, 1 walls" in capsys.readouterr().out   # 4 x 4 x 4 lattice
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_commands_are_registered():
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    for name in ("run", "demo", "check", "bench"):
        assert name in sub.choices


def test_run_writes_series(tmp_path, capsys):
    pytest.importorskip("tetwear._core")
    scene = tmp_path / "s.toml"
    scene.write_text(GOOD)
    out = tmp_path / "out"
    assert main(["run", str(scene), "--out", str(out)]) == 0
    assert "wrote 5 outputs" in capsys.readouterr().out
    names = {p.name for p in out.iterdir()}
    assert {"particles.pvd", "wall0.pvd", "stats.csv", "checkpoint.twck", "run.log", "scene.resolved.toml",
            "particles_00004.vtu", "wall0_00004.vtu"} <= names
    # a fresh run into the same folder replaces the old series rather than mixing with it
    assert main(["run", str(scene), "--out", str(out), "--until", "0.002", "--quiet"]) == 0
    assert not (out / "particles_00004.vtu").exists() and (out / "particles_00002.vtu").exists()


def test_demo_runs(tmp_path, capsys):
    pytest.importorskip("tetwear._core")
    out = tmp_path / "demo"
    # the first 0.04 s of the demo scene: enough to see it build, insert and write
    assert main(["demo", "--out", str(out), "--until", "0.04", "--quiet"]) == 0
    lines = (out / "stats.csv").read_text().splitlines()
    assert len(lines) == 1 + 3 and int(lines[-1].split(",")[2]) > 0   # t = 0, 0.02, 0.04; particles


# --- through the installed command, as a user runs it ----------------------------------------------

REPO = Path(__file__).resolve().parents[2]
TETWEAR = REPO / ".venv" / "bin" / "tetwear"


def _tetwear(*args, cwd):
    return subprocess.run([str(TETWEAR), *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=300)


def test_a_reader_that_stops_reading_ends_the_command_without_a_traceback(tmp_path):
    # `tetwear check --reference | head -20` (README): the reader closes the pipe early, and under load
    # the command's later writes fail. Here the pipe is closed before the command's first write, so
    # the write fails every time rather than by a race.
    p = subprocess.Popen([str(TETWEAR), "check", "--reference"], cwd=tmp_path, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE)
    p.stdout.close()
    err = p.stderr.read().decode()
    assert p.wait(timeout=120) == 0, err               # the reader's choice, not an error
    assert "Traceback" not in err and "BrokenPipe" not in err, err


def _scene(tmp_path, old, new):
    assert old in GOOD
    p = tmp_path / "s.toml"
    p.write_text(GOOD.replace(old, new))
    return p


def test_run_and_check_print_the_same_time_step_warnings(tmp_path):
    # dt = tc/5 is stable and creates no energy (limits 0.50 tc and 0.38 tc at e = 0.5) but is
    # coarse: both commands warn, with the same words, from the one guard module.
    scene = _scene(tmp_path, "end_time_s = 0.004", "end_time_s = 0.004\ndt_fraction = 0.2")
    run = _tetwear("run", scene, "--out", tmp_path / "out", "--quiet", cwd=tmp_path)
    check = _tetwear("check", scene, "--build", cwd=tmp_path)
    assert run.returncode == 0 and check.returncode == 0, (run.stderr, check.stderr)
    from_run = [ln for ln in run.stderr.splitlines() if ln.startswith("warning: ")]
    from_check = [ln.strip() for ln in check.stdout.splitlines() if ln.strip().startswith("warning: ")]
    assert from_run and from_run == from_check
    assert any("5 steps per collision time" in ln for ln in from_run), from_run


def test_run_and_check_stop_a_too_large_time_step_with_the_same_message(tmp_path):
    scene = _scene(tmp_path, "end_time_s = 0.004", "end_time_s = 0.004\ndt_fraction = 0.6")
    run = _tetwear("run", scene, "--out", tmp_path / "out", cwd=tmp_path)
    check = _tetwear("check", scene, "--build", cwd=tmp_path)
    assert run.returncode == 2 and check.returncode == 2
    assert run.stderr == check.stderr and len(run.stderr.splitlines()) == 1
    assert "simulation.dt_fraction = 0.6" in run.stderr and "safe range: dt_fraction <= 0.379" in run.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("where", ["scene", "flag"])
def test_more_threads_than_the_machine_has_exit_2_before_writing(tmp_path, where):
    limit = os.cpu_count()
    if where == "scene":
        scene = _scene(tmp_path, "end_time_s = 0.004", "end_time_s = 0.004\nthreads = 100000")
        flags, key = [], "simulation.threads"
    else:
        scene = _scene(tmp_path, "end_time_s = 0.004", "end_time_s = 0.004")
        flags, key = ["--threads", "100000"], "--threads"
    out = tmp_path / "out"
    r = _tetwear("run", scene, "--out", out, *flags, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.splitlines()) == 1
    assert key in r.stderr and f"1..{limit}" in r.stderr and "100000" in r.stderr, r.stderr
    assert not out.exists() or not any(out.iterdir())


def _stderr_through_a_terminal(cmd, cwd):
    """Runs cmd with its stderr on a pseudo-terminal (where the progress bar draws) and returns
    (exit status, what it wrote there)."""
    import pty
    master, slave = pty.openpty()
    proc = subprocess.Popen([str(c) for c in cmd], cwd=cwd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=slave)
    os.close(slave)
    seen = b""
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:   # the child closed the terminal
            break
        if not data:
            break
        seen += data
    os.close(master)
    return proc.wait(timeout=300), seen.decode(errors="replace")


def test_an_accelerated_wear_run_shows_the_service_it_has_worn(tmp_path):
    # a x t in hours beside the simulated time: the sliding sphere (a = 1 in the file) at a = 36,
    # so the 0.5 s of the run wear 18 s (0.005 h at its end); at a = 1 the bar shows time only.
    # The pseudo-terminal reports no size while pytest sets $COLUMNS: the bar must draw even so.
    pytest.importorskip("tetwear._core")
    src = REPO / "meshes" / "sweeps" / "sliding_sphere.toml"
    text = src.read_text().replace('geo = "strip.geo"', f'geo = "{src.parent / "strip.geo"}"')
    assert "acceleration = 1.0" in text
    fast = tmp_path / "fast.toml"
    fast.write_text(text.replace("acceleration = 1.0", "acceleration = 36.0"))
    rc, bar = _stderr_through_a_terminal([TETWEAR, "run", fast, "--out", tmp_path / "fast", "--until", "0.5"], tmp_path)
    assert rc == 0, bar
    assert "t = 0.5/0.5 s" in bar and "service 0.005 h" in bar, bar[-400:]
    rc, bar = _stderr_through_a_terminal([TETWEAR, "run", src, "--out", tmp_path / "plain", "--until", "0.1"], tmp_path)
    assert rc == 0 and "t = 0.1/0.1 s" in bar and "service" not in bar, bar[-400:]


def test_check_build_says_what_became_of_a_periodic_liner_s_ends(tmp_path):
    # The pilot mill's liner is one period of the mill's axis: built, its ends are joined.
    pytest.importorskip("tetwear._core")
    r = _tetwear("check", "--build", REPO / "meshes" / "mill" / "mill.toml", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "walls[0]: 23,570 tetrahedra, remove mode, ends joined across the period (2,518 end faces paired)" in r.stdout
