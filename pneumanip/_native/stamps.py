"""A stamp on each object of the user cache, so that no object reaches a process's linker unless this user's
pneumanip wrote it there from numba's own compile.

LLVM's linker crashes the process on a malformed object, and a well-formed one with damaged code crashes it
when called. The SHA-256 a note records catches an object damaged after it was written, but not one whose note
was made to match it (the SHA-256 recomputed). The stamp is an HMAC-SHA-256 of the object's SHA-256 under a key
of 32 random bytes kept beside the objects (``stamp.key``, readable by the user alone, in a folder no one else
can write): a note made to match without the key carries no valid stamp, and its object is compiled again and
replaced, never linked. Linking such an object in a child process first would catch a malformed object but not
damaged code that links. The objects a wheel ships are part of the install, as its Python sources are, and
carry no stamp.
"""

import functools
import hashlib
import hmac
import os
from pathlib import Path

from pneumanip._files import warn_once

KEY = "stamp.key"


@functools.cache
def _key(folder: Path) -> bytes | None:
    """The folder's key (made where missing: written whole to a temporary file, then linked into place, so two
    processes at once agree on one), or None where it cannot be made or others could read or replace it."""
    path = folder / KEY
    if not path.exists():
        tmp = folder / f".tmp-key-{os.getpid()}"
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
            with os.fdopen(fd, "wb") as f:
                f.write(os.urandom(32))
            os.link(tmp, path)
        except OSError:
            pass  # another process linked its key first (read below), or the folder cannot be written
        finally:
            tmp.unlink(missing_ok=True)
    try:
        st = path.stat()
        key = path.read_bytes()
    except OSError:
        return None
    if st.st_uid not in (os.getuid(), 0) or st.st_mode & 0o077 or len(key) != 32:
        return None
    return key


def stamp(folder: Path, sha256: str) -> str | None:
    """The stamp of an object of SHA-256 ``sha256`` (hex) in ``folder``, or None where the folder has no key."""
    key = _key(folder)
    return None if key is None else hmac.new(key, sha256.encode(), hashlib.sha256).hexdigest()


def stamped(path: Path, note: dict) -> bool:
    """Whether the object at ``path`` may be linked: its ``note`` carries the stamp of the SHA-256 it records
    (checked against the object by the caller); said once where it does not."""
    expected = stamp(path.parent, str(note.get("sha256")))
    if expected is not None and hmac.compare_digest(expected, str(note.get("stamp", ""))):
        return True
    warn_once(path, f"pneumanip: warning: the compiled kernel {path} was not written by this user's pneumanip (its "
                    f"note has no valid stamp: altered, or {KEY} beside it replaced): compiled again and replaced")
    return False
