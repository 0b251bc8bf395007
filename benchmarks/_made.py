"""How a benchmark's results were made, and writing them: every results file says how it was made."""

import importlib.util
import json
import os
import platform
import re
import subprocess
import sys
import time
from pathlib import Path


def made_by() -> dict:
    """The command, the code (pneumanip's version and git commit where it runs from a checkout), the versions
    that set the speed (MuJoCo, numba, llvmlite, NumPy, Python), the machine (CPU, cores, load) and the time."""
    import llvmlite
    import mujoco
    import numpy

    from pneumanip import __version__

    root = Path(__file__).parents[1]
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                                timeout=10).stdout.strip() or None
        dirty = bool(subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                                    capture_output=True, text=True, timeout=10).stdout.strip())
    except (OSError, subprocess.SubprocessError):
        commit, dirty = None, None
    try:  # read, not imported: a run that never imports numba stays that way
        text = (Path(importlib.util.find_spec("numba").origin).parent / "_version.py").read_text()
        numba_version = re.search(r'"version": "([^"]+)"', text).group(1)
    except (OSError, AttributeError):
        numba_version = None
    return {"command": " ".join([Path(sys.executable).name, *sys.argv]), "pneumanip": __version__,
            "commit": commit, "uncommitted_changes": dirty, "mujoco": mujoco.__version__, "numba": numba_version,
            "llvmlite": llvmlite.__version__, "numpy": numpy.__version__, "python": platform.python_version(),
            "cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
            "load_average": os.getloadavg()[0], "date": time.strftime("%Y-%m-%dT%H:%M:%S%z")}


def write_results(path: str | None, out: dict) -> None:
    """``out`` with :func:`made_by` as its ``made_by``: written to ``path`` (if given) and printed as one line."""
    out = {**out, "made_by": made_by()}
    if path:
        with open(path, "w") as f:
            json.dump(out, f, indent=1)
    print(json.dumps(out))
