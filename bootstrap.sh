#!/usr/bin/env bash
# Sets up everything tetwear needs on a Debian 12 machine, then runs one job:
#   ./bootstrap.sh demo    install what is missing, build, run `tetwear demo`
#   ./bootstrap.sh test    install what is missing, build, run every test (ctest + pytest)
#   ./bootstrap.sh build   install what is missing and build only
# Idempotent: each stage is skipped when its result is already there and up to date.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$here"
job="${1:-build}"; shift || true

APT_PACKAGES=(cmake ninja-build g++ libeigen3-dev libcgal-dev libgmp-dev libmpfr-dev libgtest-dev
              python3-venv python3-dev ccache
              # the gmsh wheel links these X/GL libraries even when run headless
              libglu1-mesa libgl1 libopengl0 libxrender1 libxcursor1 libxfixes3 libxext6 libxft2
              libfontconfig1 libxinerama1 libx11-6)
missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "[bootstrap] installing Debian packages: ${missing[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi

PY="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
  echo "[bootstrap] creating .venv"
  "$PY" -m venv .venv
fi
VPY="$here/.venv/bin/python"
stamp=.venv/.requirements.sha
want="$(sha256sum requirements.txt | cut -d' ' -f1)"
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "[bootstrap] installing Python packages"
  "$VPY" -m pip install -q --upgrade pip
  "$VPY" -m pip install -q -r requirements.txt
  echo "$want" > "$stamp"
fi

BUILD="${TETWEAR_BUILD_DIR:-build}"
if [ ! -f "$BUILD/build.ninja" ]; then
  cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=Release -DPython_EXECUTABLE="$VPY" >/dev/null
fi
cmake --build "$BUILD" -j "$(nproc)" | grep -vE '^\[[0-9]+/[0-9]+\] (Building|Linking)' || true
[ "${PIPESTATUS[0]}" -eq 0 ] || { echo "[bootstrap] build failed"; exit 1; }

# The package runs from the source tree: python/ and the extension in $BUILD/pkg are put on the
# venv's path. The console scripts are those the wheel declares ([project.scripts] in
# pyproject.toml), written by the same generator pip uses when it installs the wheel, so `tetwear`
# here is exactly the installed entry point (its main() runs under `if __name__ == "__main__"`,
# which Dask's spawned worker processes rely on).
site="$("$VPY" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
printf '%s\n%s\n' "$here/python" "$here/$BUILD/pkg" > "$site/tetwear-dev.pth"
"$VPY" - "$here/pyproject.toml" <<'PYEOF'
import sys, sysconfig, tomllib
from pip._vendor.distlib.scripts import ScriptMaker
scripts = tomllib.load(open(sys.argv[1], "rb"))["project"]["scripts"]
maker = ScriptMaker(None, sysconfig.get_paths()["scripts"])
maker.clobber, maker.variants, maker.set_mode = True, {""}, True
for name, target in scripts.items():
    maker.make(f"{name} = {target}")
PYEOF

case "$job" in
  build) ;;
  demo)
    .venv/bin/tetwear demo --out runs/demo "$@" ;;
  test)
    ctest --test-dir "$BUILD" --output-on-failure -j "$(nproc)" "$@"
    .venv/bin/python -m pytest -q tests/python ;;
  *) echo "usage: ./bootstrap.sh [build|demo|test]"; exit 2 ;;
esac
