"""What the tests of bad input share: a scene file made from the transfer example, the command line in a process
of its own, and the check that an error is one line."""

import os
import re
import resource
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).parents[1]
EXAMPLE = ROOT / "examples" / "transfer"
GIB = 1 << 30


def scene_file(tmp_path, text: str = "", *, replace: tuple[str, str] | None = None) -> Path:
    """The transfer example's scene file beside its MJCF in ``tmp_path``, with ``text`` after ``model = ...``
    and ``replace`` (old, new) applied."""
    (tmp_path / "transfer.xml").write_text((EXAMPLE / "transfer.xml").read_text())
    src = (EXAMPLE / "transfer.toml").read_text()
    src = src.replace('model = "transfer.xml"\n', f'model = "transfer.xml"\n{text}\n')
    if replace:
        assert replace[0] in src, replace[0]
        src = src.replace(*replace)
    path = tmp_path / "scene.toml"
    path.write_text(src)
    return path


def cli(*args, cwd=None, timeout: float = 300, memory_gib: int | None = None) -> subprocess.CompletedProcess:
    """``pneumanip *args`` in a process of its own (this tree's package), its address space limited to
    ``memory_gib`` where given."""
    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (memory_gib * GIB, memory_gib * GIB))

    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "pneumanip", *map(str, args)], capture_output=True, text=True,
                          env=env, cwd=cwd, timeout=timeout, preexec_fn=limit if memory_gib else None)


def one_line(err: str, pattern: str) -> None:
    """``err`` is one line matching ``pattern``, besides a scene file's note on an actuator converted."""
    lines = [line for line in err.strip().splitlines() if not line.startswith("pneumanip: note: actuator")]
    assert len(lines) == 1 and re.search(pattern, lines[0]), err
