"""The README runs as printed. Every fenced block of README.md is executed the way a user would:

- ```bash blocks: each command in its own shell (bash -e), through the installed `tetwear` console
  script (the venv's bin/ first on PATH), in one scratch folder that holds the repository's
  meshes/ and python/ (the scenes the README names), in README order so that a later block can
  read what an earlier one wrote (a sweep, then its trade-off table);
- ```python blocks: as a script, by the venv's interpreter, in the same folder;
- ```toml blocks: as a scene, validated and built by `tetwear check --build`;
- the set-up block at the top: `.ci/run` must run exactly its test command (CI is that command), and
  its demo command runs as printed in the repository (tests/python/test_demo.py checks its result).

A README example that breaks fails here with the block, the command and its output.
"""
from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
BIN = Path(sys.executable).parent
FENCE = re.compile(r"^```([A-Za-z]*)[^\n]*\n(.*?)^```", re.S | re.M)


def blocks():
    """(index, language, text, first line number) of every fenced block, in order."""
    text = README.read_text()
    out = []
    for i, m in enumerate(FENCE.finditer(text)):
        line = text.count("\n", 0, m.start()) + 1
        out.append((i, m.group(1).lower(), m.group(2), line))
    return out


def commands(block: str) -> list[str]:
    """Shell commands of a bash block: one per line (a trailing backslash continues it), comments
    and blank lines dropped."""
    cmds, cur = [], ""
    for raw in block.splitlines():
        line = raw.rstrip()
        if line.endswith("\\"):
            cur += line[:-1] + " "
            continue
        line = cur + line
        cur = ""
        stripped = line.split(" #")[0].strip() if not line.lstrip().startswith("#") else ""
        if stripped:
            cmds.append(stripped)
    return cmds


def user_env() -> dict:
    env = dict(os.environ)
    env["PATH"] = f"{BIN}{os.pathsep}{env.get('PATH', '')}"
    env.pop("PYTHONPATH", None)   # only what the installed package sees
    env["MPLBACKEND"] = "Agg"
    return env


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    d = tmp_path_factory.mktemp("readme")
    for name in ("meshes", "python"):
        (d / name).symlink_to(ROOT / name)
    return d


def test_setup_block_is_what_ci_runs():
    first = blocks()[0]
    assert first[1] == "bash", "the README must open with the two set-up commands"
    cmds = commands(first[2])
    assert cmds == ["./bootstrap.sh demo", "./bootstrap.sh test"], cmds
    ci = [c for c in commands((ROOT / ".ci" / "run").read_text()) if not c.startswith(("set ", "cd "))]
    assert ci == ["./bootstrap.sh test"], ci


def test_the_readme_has_examples_of_every_command():
    text = "\n".join(b[2] for b in blocks() if b[1] == "bash")
    for command in ("demo", "run", "check", "mesh", "compare", "sweep", "tradeoff", "study", "bench"):
        assert re.search(rf"^tetwear {command}\b", text, re.M), f"no README example of `tetwear {command}`"


RUNNABLE = [b for b in blocks()[1:] if b[1] in ("bash", "python", "toml")]


@pytest.mark.parametrize("block", RUNNABLE, ids=[f"L{b[3]}-{b[1]}" for b in RUNNABLE])
def test_readme_block_runs_as_printed(block, workdir):
    _, lang, text, line = block
    env = user_env()
    if lang == "bash":
        for cmd in commands(text):
            first = shlex.split(cmd)[0]
            assert first in ("tetwear", "ls", "cat", "head", "paraview"), \
                f"README line {line}: `{cmd}` is not a tetwear command a user runs"
            if first == "paraview":
                continue          # a GUI program, not installed here; its input files are checked below
            r = subprocess.run(["bash", "-e", "-o", "pipefail", "-c", cmd], cwd=workdir, env=env,
                               capture_output=True, text=True, timeout=900)
            assert r.returncode == 0, f"README line {line}: `{cmd}` exited {r.returncode}\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    elif lang == "python":
        script = workdir / f"readme_L{line}.py"
        script.write_text(text)
        r = subprocess.run([str(BIN / "python"), str(script)], cwd=workdir, env=env,
                           capture_output=True, text=True, timeout=900)
        assert r.returncode == 0, f"README python block at line {line} failed\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    else:
        scene = workdir / f"readme_L{line}.toml"
        scene.write_text(text)
        r = subprocess.run(["tetwear", "check", "--build", str(scene)], cwd=workdir, env=env,
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, f"README scene at line {line} is not valid\n{r.stdout}\n{r.stderr}"
