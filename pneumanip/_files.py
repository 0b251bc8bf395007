"""Files written so that a killed process or another one at the same time leaves nothing half-done."""

import os
from pathlib import Path


def write_atomic(path: Path, data: bytes) -> bool:
    """Write ``path`` through a temporary file renamed into place (a killed process leaves none half-written);
    False where it cannot be written."""
    import tempfile

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-")
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError:
        return False
    return True


def keep_newest(paths: list[Path], keep: int) -> None:
    """Remove all but the ``keep`` most recently written of ``paths`` (where another process did not first)."""
    try:
        for path in sorted(paths, key=lambda p: p.stat().st_mtime, reverse=True)[keep:]:
            path.unlink(missing_ok=True)
    except OSError:
        pass
