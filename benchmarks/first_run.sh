#!/bin/sh
# First run after a wheel install, read-only, against warm runs. Needs root (a read-only bind mount).
# Usage: benchmarks/first_run.sh [PYTHON]   (PYTHON: an interpreter with pneumanip's dependencies; default python3)
# The wheel (built in this environment, so it ships the kernels compiled ahead: hatch_build.py) goes into a fresh venv whose only other site directory is PYTHON's (a .pth line), its package
# directory is mounted read-only, and numba then caches in the user cache dir ($XDG_CACHE_HOME/numba), emptied first.
set -e
PY=${1:-python3}
HERE=$(cd "$(dirname "$0")/.." && pwd)
W=$(mktemp -d)
"$PY" -m pip wheel -q --no-deps --no-build-isolation "$HERE" -w "$W/wheel"  # in this environment: the kernels compiled ahead ship (hatch_build.py)
"$PY" -m venv "$W/venv"
SP=$("$W/venv/bin/python" -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")
"$W/venv/bin/pip" install -q --no-deps "$W"/wheel/*.whl
"$PY" -c "import sysconfig; print(sysconfig.get_paths()['purelib'])" > "$SP/zz_deps.pth"
mount --bind "$SP/pneumanip" "$SP/pneumanip" && mount -o remount,bind,ro "$SP/pneumanip"
trap 'umount "$SP/pneumanip"; rm -rf "$W"' EXIT
cd "$W"
for what in "first run" "warm" "warm" "warm"; do
  start=$(date +%s.%N)
  env -u PYTHONPATH XDG_CACHE_HOME="$W/cache" "$W/venv/bin/python" -m pneumanip run gantry --no-progress >/dev/null 2>&1
  echo "pneumanip run gantry, $what: $(echo "$(date +%s.%N) - $start" | bc) s"
done
for what in "first run" "warm"; do
  start=$(date +%s.%N)
  env -u PYTHONPATH XDG_CACHE_HOME="$W/cache" "$W/venv/bin/python" -m pneumanip run tsiclon --no-progress >/dev/null 2>&1
  echo "pneumanip run tsiclon, $what: $(echo "$(date +%s.%N) - $start" | bc) s"
done
start=$(date +%s.%N)
env -u PYTHONPATH XDG_CACHE_HOME="$W/cache" "$W/venv/bin/python" -m pneumanip scenes >/dev/null
echo "pneumanip scenes: $(echo "$(date +%s.%N) - $start" | bc) s"
echo "numba cache: $(find "$W/cache" -name '*.nbi' | wc -l) index files in $W/cache/numba (none in the read-only package)"
env -u PYTHONPATH XDG_CACHE_HOME="$W/cache" "$W/venv/bin/python" -c "
import sys
from pneumanip._native import objects as _native
from pneumanip.episode.loop import run
from pneumanip.registry import get_scene
for scene in ('gantry', 'tsiclon'):
    run(get_scene(scene), duration_s=0.01)
print('a gantry and a tsiclon run in a fresh process: numba imported:', 'numba' in sys.modules, '; kernels loaded from:',
      sorted({p.parent.name + '/' for p in _native.loaded.values()}))"
