"""Files written so that a killed process or another one at the same time leaves nothing half-done, and the
user cache's folders kept private."""

import os
import sys
from pathlib import Path

PRIVATE = 0o700
"""The mode of the user cache's folders: the objects in them are machine code this process runs."""


def _own(st: os.stat_result) -> bool:
    return st.st_uid in (os.getuid(), 0)  # root's files: root could write anything of the user's anyway


def private_folder(folder: Path) -> bool:
    """``folder`` made where missing (mode 0700, and its missing parents) and checked: the user's own (or
    root's) and writable by nobody else, its mode tightened to 0700 where it is the user's own and looser;
    False where it is not the user's, or cannot be made or tightened."""
    try:
        missing = [p for p in (folder, *folder.parents) if not p.exists()]
        for p in reversed(missing):
            p.mkdir(mode=PRIVATE, exist_ok=True)
        st = folder.stat()
        if not _own(st):
            return False
        if st.st_mode & 0o077:
            os.chmod(folder, PRIVATE)
        return True
    except OSError:
        return False


def trusted(path: Path) -> bool:
    """Whether the file (or folder) at ``path`` is the user's own (or root's) and writable by nobody else."""
    try:
        st = path.stat()
    except OSError:
        return False
    return _own(st) and not st.st_mode & 0o022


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


def cache_dir() -> Path:
    """Where objects are kept: ``PNEUMANIP_CACHE_DIR``, ``$XDG_CACHE_HOME/pneumanip`` or ``~/.cache/pneumanip``."""
    if os.environ.get("PNEUMANIP_CACHE_DIR"):
        return Path(os.environ["PNEUMANIP_CACHE_DIR"])
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "pneumanip"


_warned: set[Path] = set()


def object_folder() -> Path | None:
    """The user cache's folder of objects, made private (0700) where missing; None, said once per process on
    stderr, where it is another user's or others can write it (its objects are not run, nor new ones kept)."""
    folder = cache_dir() / "native"
    if private_folder(cache_dir()) and private_folder(folder):
        return folder
    warn_once(folder, f"pneumanip: warning: the cache {folder} is not this user's own or others can write it: its "
                      "compiled kernels are not used and every run compiles them (about 20 s); set PNEUMANIP_CACHE_DIR "
                      "to a folder of your own")
    return None


def warn_once(key, text: str) -> None:
    """``text`` on stderr, the first time ``key`` is warned of in this process."""
    if key not in _warned:
        _warned.add(key)
        sys.stderr.write(text + "\n")
