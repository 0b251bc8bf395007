"""The wheel's build hook: pneumanip's kernels compiled ahead and shipped in the wheel (``pneumanip/_ahead``).

A fresh install's first run then loads their machine code (:mod:`pneumanip._native.objects`) instead of
waiting for numba to compile it. The hook runs ``pneumanip compile`` from the source tree in a
subprocess of the building Python, with numba compiling for the generic CPU of the build
machine's architecture (``NUMBA_CPU_NAME=generic``: no instruction its oldest CPUs lack) into
empty caches. The objects are machine code for one Python, platform and set of dependency
versions, so the wheel is tagged for this Python and platform; where any of them differs at run
time, the objects' digests do not match and pneumanip compiles as it would without them.

Where the building Python cannot run pneumanip (an isolated build, whose environment has hatchling
but not numba and MuJoCo), the wheel is built without objects, pure Python, and the build says so.
Build with ``pip wheel --no-build-isolation`` in pneumanip's environment to ship them;
``PNEUMANIP_WHEEL_WITHOUT_OBJECTS=1`` leaves them out.
"""

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from hatchling.builders.hooks.plugin.interface import BuildHookInterface


class CompileAhead(BuildHookInterface):
    def initialize(self, version, build_data):
        self._work = None
        if self.target_name != "wheel" or version == "editable" or os.environ.get("PNEUMANIP_WHEEL_WITHOUT_OBJECTS"):
            return  # an editable install runs from the source tree, which compiles into the user cache
        self._work = work = Path(tempfile.mkdtemp(prefix="pneumanip-ahead-"))
        env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}  # numba's defaults, as a user's
        env.update(PYTHONPATH=self.root, PNEUMANIP_CACHE_DIR=str(work / "cache"), NUMBA_CACHE_DIR=str(work / "numba"),
                   NUMBA_CPU_NAME="generic")  # numba's features for the generic CPU: none
        out = subprocess.run([sys.executable, "-m", "pneumanip", "compile", "--json"], env=env, cwd=work,
                             capture_output=True, text=True)
        objects = sorted(p for p in (work / "cache" / "native").glob("[!.]*") if p.suffix in (".o", ".json")) \
            if out.returncode == 0 else []
        if not objects:
            why = (out.stderr.strip().splitlines() or ["no objects written"])[-1]
            self.app.display_warning(f"pneumanip: a wheel without compiled-ahead kernels ({why}); a first run "
                                     "compiles them. Build with --no-build-isolation in pneumanip's environment.")
            return
        for path in objects:
            build_data["force_include"][str(path)] = f"pneumanip/_ahead/{path.name}"
        build_data["pure_python"] = False  # machine code inside: tagged for this Python and platform
        build_data["infer_tag"] = True

    def finalize(self, version, build_data, artifact_path):
        if self._work is not None:
            shutil.rmtree(self._work, ignore_errors=True)
