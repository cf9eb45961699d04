"""Checkpoints are atomic and whole, and a resumed run equals the uninterrupted one bit for bit:
stopped at a time (--until) and resumed, or killed with SIGKILL mid-run and resumed."""
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from tetwear.run.checkpoint import read_checkpoint, write_checkpoint
from tetwear.errors import InputError


def test_round_trip(tmp_path):
    p = tmp_path / "c.twck"
    state = bytes(range(256)) * 10
    write_checkpoint(p, {"step": 7, "times": [0.0, 0.1]}, state)
    meta, got = read_checkpoint(p)
    assert meta == {"step": 7, "times": [0.0, 0.1]} and got == state


@pytest.mark.parametrize("damage", ["flip", "truncate", "empty"])
def test_damaged_checkpoint_is_refused(tmp_path, damage):
    p = tmp_path / "c.twck"
    write_checkpoint(p, {"step": 1}, b"engine state")
    data = bytearray(p.read_bytes())
    if damage == "flip":
        data[20] ^= 0x01
    elif damage == "truncate":
        data = data[:-5]
    else:
        data = bytearray()
    p.write_bytes(bytes(data))
    with pytest.raises(InputError) as e:
        read_checkpoint(p)
    assert str(p) in str(e.value)


def test_a_crash_while_writing_keeps_the_previous_checkpoint(tmp_path, monkeypatch):
    p = tmp_path / "c.twck"
    write_checkpoint(p, {"step": 1}, b"old")

    def crash(src, dst):
        raise OSError("disk full")
    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(OSError):
        write_checkpoint(p, {"step": 2}, b"new")
    monkeypatch.undo()
    assert read_checkpoint(p) == ({"step": 1}, b"old")
    assert [q.name for q in tmp_path.iterdir()] == ["c.twck"]   # no temporary left behind


# --- resume equals the uninterrupted run --------------------------------------------------------

# Everything with state: a seeded inserter at a rate, friction with tangential and rolling history,
# a periodic axis, a vibrating wall, deletion. 10,000 steps of ~150 spheres (about a second).
SCENE = """
name = "resume"
[simulation]
end_time_s = 0.2
seed = 11

[contact]
collision_time_s = 1e-3
restitution = 0.5
sliding_friction = 0.4
rolling_friction = 0.05

[domain.periodic]
x = [0.0, 0.1]

[[particles]]
type = "box_insert"
box_m = [[0.0, 0.0, 0.05], [0.1, 0.05, 0.12]]
radius_min_m = 0.004
radius_max_m = 0.006
density_kg_m3 = 2500.0
rate_per_s = 1500.0
max_particles = 150
velocity_m_s = [0.0, 0.0, -0.5]

[[walls]]
type = "plane"
normal = [0.0, 0.0, 1.0]
[walls.motion]
law = "sine"
direction = [1.0, 0.0, 0.0]
amplitude_m = 0.003
frequency_hz = 15.0

[[walls]]
type = "plane"
point_m = [0.0, 0.0, 0.0]
normal = [0.0, 1.0, 0.0]

[[walls]]
type = "plane"
point_m = [0.0, 0.05, 0.0]
normal = [0.0, -1.0, 0.0]

[[deletion]]
normal = [0.0, 0.0, -1.0]
offset_m = 0.01

[output]
interval_s = 0.01
checkpoint_every_steps = 1500
"""


def particle_state(sim):
    p = sim.particles
    return {k: np.array(getattr(p, k)) for k in ("id", "radius", "position", "velocity", "omega")}


def assert_same_particles(a, b):
    for k in a:
        assert a[k].shape == b[k].shape and np.array_equal(a[k], b[k]), k   # bit for bit


def read(out, name):
    return (out / name).read_bytes()


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("scene")
    (d / "resume.toml").write_text(SCENE)
    return d / "resume.toml"


@pytest.fixture(scope="module")
def straight(scene_file, tmp_path_factory):
    pytest.importorskip("tetwear._core")
    from tetwear.run.runner import Run
    out = tmp_path_factory.mktemp("straight")
    model = Run(scene_file, out, quiet=True).run()
    return out, particle_state(model.sim), int(model.sim.step_count)


def test_stop_and_resume_is_bit_exact(scene_file, straight, tmp_path):
    from tetwear.run.runner import Run
    ref_out, ref, ref_steps = straight
    out = tmp_path / "out"
    # stop between outputs and off the checkpoint grid: the final checkpoint and the provisional
    # last output are what resume must deal with
    half = Run(scene_file, out, quiet=True, until=0.1033).run()
    assert 0 < half.sim.step_count < ref_steps
    model = Run(scene_file, out, quiet=True, resume=True).run()
    assert model.sim.step_count == ref_steps
    assert_same_particles(particle_state(model.sim), ref)
    assert read(out, "stats.csv") == read(ref_out, "stats.csv")
    for series in ("particles", "wall0", "wall1", "wall2"):
        assert read(out, f"{series}.pvd") == read(ref_out, f"{series}.pvd")
    assert sorted(p.name for p in out.glob("*.vtu")) == sorted(p.name for p in ref_out.glob("*.vtu"))


def test_killed_run_resumes_bit_exact(scene_file, straight, tmp_path):
    ref_out, ref, ref_steps = straight
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    cmd = [sys.executable, "-m", "tetwear.cli", "run", str(scene_file), "--out", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, env=env)
    ckpt = out / "checkpoint.twck"
    deadline = time.monotonic() + 60
    while not ckpt.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert ckpt.exists(), "the run ended before its first checkpoint: make the scene longer"
    step_at_kill = read_checkpoint(ckpt)[0]["step"]
    if step_at_kill >= ref_steps:
        pytest.fail("the run finished before it could be killed: make the scene longer")
    r = subprocess.run(cmd + ["--resume"], env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert read(out, "stats.csv") == read(ref_out, "stats.csv")
    assert read(out, "particles.pvd") == read(ref_out, "particles.pvd")
    import meshio
    last = f"particles_{len(list(ref_out.glob('particles_*.vtu'))) - 1:05d}.vtu"
    a, b = meshio.read(out / last), meshio.read(ref_out / last)
    assert np.array_equal(a.points, b.points)
    for k in ("id", "radius", "velocity", "angular_velocity"):
        assert np.array_equal(a.point_data[k], b.point_data[k]), k


def test_terminated_run_checkpoints_and_resumes_bit_exact(scene_file, straight, tmp_path):
    """SIGTERM (a batch scheduler's end of a job) stops a run as Ctrl-C does: a checkpoint where it
    stands, exit status 130, and a resume that equals the uninterrupted run."""
    ref_out, ref, ref_steps = straight
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    cmd = [sys.executable, "-m", "tetwear.cli", "run", str(scene_file), "--out", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, env=env, stderr=subprocess.PIPE, text=True)
    ckpt = out / "checkpoint.twck"
    deadline = time.monotonic() + 60
    while not ckpt.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    first = read_checkpoint(ckpt)[0]["step"] if ckpt.exists() else None
    proc.send_signal(signal.SIGTERM)
    err = proc.communicate()[1]
    if proc.returncode == 0:
        pytest.fail("the run finished before it could be terminated: make the scene longer")
    assert proc.returncode == 130, err
    assert "interrupted" in err
    assert first is not None and read_checkpoint(ckpt)[0]["step"] >= first
    r = subprocess.run(cmd + ["--resume"], env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert read(out, "stats.csv") == read(ref_out, "stats.csv")
    assert read(out, "particles.pvd") == read(ref_out, "particles.pvd")


def test_resume_refuses_another_scene(scene_file, straight, tmp_path):
    from tetwear.run.runner import Run
    from tetwear.model.scene import Scene
    ref_out = straight[0]
    other = Scene.from_toml(scene_file).with_overrides({"contact.restitution": 0.6})
    with pytest.raises(InputError) as e:
        Run(other, ref_out, quiet=True, resume=True).run()
    assert "checkpoint.twck: scene: expected the scene that wrote the checkpoint" in str(e.value)
    with pytest.raises(InputError) as e:
        Run(scene_file, tmp_path / "empty", quiet=True, resume=True).run()
    assert "--resume" in str(e.value)
    assert not (tmp_path / "empty").exists()


# An interrupt (Ctrl-C, SIGTERM) lands between any two statements, so also inside an output's
# writes. Each case interrupts the output of step 2000 (the first after the checkpoint at 1500) just
# before or just after one of its files is written; the run must leave a checkpoint that matches its
# files, and the resume must equal the uninterrupted run.
@pytest.mark.parametrize("when", ["before", "after"])
@pytest.mark.parametrize("target", ["particles_00004.vtu", "particles.pvd", "stats.csv"])
def test_an_interrupt_inside_an_output_leaves_a_resumable_run(scene_file, straight, tmp_path, monkeypatch,
                                                              target, when):
    from tetwear.run import output
    from tetwear.run.runner import Run
    ref_out = straight[0]
    out = tmp_path / "out"
    real_text, real_particles = output.atomic_write_text, output.write_particles
    def interrupting(real):
        def write(path, *args, **kwargs):
            hit = os.path.basename(str(path)) == target and stats_rows() == 4
            if hit and when == "before":
                raise KeyboardInterrupt
            real(path, *args, **kwargs)
            if hit and when == "after":
                raise KeyboardInterrupt
        return write

    def stats_rows():   # rows on disk: 4 while output 4 (step 2000) is being written
        p = out / "stats.csv"
        return len(p.read_text().splitlines()) - 1 if p.exists() else 0

    monkeypatch.setattr(output, "atomic_write_text", interrupting(real_text))
    monkeypatch.setattr(output, "write_particles", interrupting(real_particles))
    with pytest.raises(KeyboardInterrupt):
        Run(scene_file, out, quiet=True).run()
    monkeypatch.undo()
    assert read_checkpoint(out / "checkpoint.twck")[0]["step"] >= 1500
    Run(scene_file, out, quiet=True, resume=True).run()
    assert read(out, "stats.csv") == read(ref_out, "stats.csv")
    assert read(out, "particles.pvd") == read(ref_out, "particles.pvd")
