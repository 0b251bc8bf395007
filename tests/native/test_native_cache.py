"""The user cache of compiled kernels is private: its folders 0700, nothing linked that another user could write.

Oracles: the folders' modes and owners as the file system reports them; a planted or damaged object of garbage,
with a note made to match it, that crashes a process that links it; the runs' own bits with and without the
cache.
"""

import json
import os
import random
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from compiled_runs import CASES, ROOT, USE_CASES, run_in

from pneumanip._files import PRIVATE, private_folder, trusted

OTHER = 54321  # a uid of nobody on this machine
_RUN = """
import json
from pneumanip._native import objects as _native
from pneumanip.episode.loop import run
from pneumanip.scenes import get_scene
r = run(get_scene("gantry"), controller="servo", duration_s=0.2, trajectory=False)
assert r.error is None, r.error
print(json.dumps({"x": float(r.metrics["x"][0].final).hex(), "loaded": sorted(_native.loaded)}))
"""
root_only = pytest.mark.skipif(os.getuid() != 0, reason="giving a file to another user needs root")


def _run(cache: Path) -> tuple[dict, str]:
    return run_in(cache, _RUN)


def _cases(folder: Path, cache: Path, code: str = USE_CASES) -> tuple[dict, str]:
    """The cases module of compiled functions, called in a fresh process with ``cache``."""
    (folder / "cases.py").write_text(CASES)
    return run_in(cache, code, env={"PYTHONPATH": os.pathsep.join([str(folder), str(ROOT)])})


@pytest.fixture(scope="module")
def cache(two_runs):
    """A cache a run filled (made by the run, from no folder), and a run of the servo loading it."""
    return two_runs[0], _run(two_runs[0])[0]


def test_the_folders_a_run_makes_are_private(cache):
    folder, _ = cache
    for f in (folder, folder / "native"):
        assert f.stat().st_mode & 0o777 == PRIVATE, oct(f.stat().st_mode)
    assert list((folder / "native").glob("*.o"))


def test_a_folder_of_ones_own_left_open_is_closed_and_a_new_chain_is_made_private(tmp_path):
    open_one = tmp_path / "open"
    open_one.mkdir()
    os.chmod(open_one, 0o777)
    assert private_folder(open_one) and open_one.stat().st_mode & 0o777 == PRIVATE
    chain = tmp_path / "a" / "b" / "c"
    assert private_folder(chain)
    for f in (tmp_path / "a", tmp_path / "a" / "b", chain):
        assert f.stat().st_mode & 0o777 == PRIVATE


@root_only
def test_another_users_folder_or_file_is_not_trusted(tmp_path):
    theirs = tmp_path / "theirs"
    theirs.mkdir(mode=0o755)
    os.chown(theirs, OTHER, OTHER)
    assert not private_folder(theirs) and not trusted(theirs)
    f = tmp_path / "f"
    f.write_bytes(b"x")
    os.chmod(f, 0o644)
    assert trusted(f)
    os.chmod(f, 0o666)
    assert not trusted(f)  # writable by others


@root_only
def test_a_planted_object_is_never_linked_and_the_run_is_the_same(cache, tmp_path):
    """Another user replaces the servo's compiled update with garbage and writes a note whose SHA-256 matches:
    linked, it would crash the process. It is ignored, compiled again, and the run gives the same bits."""
    import hashlib

    folder, first = cache
    copy = tmp_path / "pneumanip"
    shutil.copytree(folder, copy)
    obj = next((copy / "native").glob("pneumanip.controllers.servo._update-*.o"))
    garbage = b"\x7fELF" + os.urandom(4096)
    obj.write_bytes(garbage)
    note = json.loads(obj.with_suffix(".json").read_text())
    note["sha256"] = hashlib.sha256(garbage).hexdigest()
    obj.with_suffix(".json").write_text(json.dumps(note))
    for f in (obj, obj.with_suffix(".json")):
        os.chown(f, OTHER, OTHER)
    got, err = _run(copy)  # a crash fails here
    assert got["x"] == first["x"]
    assert "pneumanip.controllers.servo._update" not in got["loaded"]  # compiled again, not loaded


@root_only
def test_a_cache_of_another_user_is_not_used_and_says_so_once(tmp_path):
    """A cache the compiled functions filled, given to another user: nothing of it is linked, the functions give
    the same results, and the run says so once."""
    mine = tmp_path / "mine"
    mine.mkdir()
    first, _ = _cases(tmp_path, mine)
    assert "cases.total" in _cases(tmp_path, mine)[0]["loaded"]  # the cache serves its own user
    theirs = tmp_path / "shared"
    shutil.copytree(mine, theirs)
    for f in (theirs, *theirs.rglob("*")):
        os.chown(f, OTHER, OTHER)
    got, err = _cases(tmp_path, theirs)
    assert got["total"] == first["total"] and got["loaded"] == []  # nothing of theirs was run
    warnings = [line for line in err.splitlines() if "is not this user's own" in line]
    assert len(warnings) == 1 and warnings[0].startswith("pneumanip: warning: the cache "), err[-2000:]


GARBAGE = b"\x7fELF" + random.Random(0).randbytes(4096)  # an ELF header and noise: LLVM's linker dies on it


def test_the_garbage_crashes_a_process_that_links_it(tmp_path):
    """The oracle of the test below: linked, the object crashes the process (SIGSEGV, rc -11)."""
    (tmp_path / "garbage.o").write_bytes(GARBAGE)
    code = (f"import sys; sys.path.insert(0, {str(ROOT)!r}); from pneumanip._native.objects import _link; "
            f"_link(open({str(tmp_path / 'garbage.o')!r}, 'rb').read(), 'f', ())")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=120)
    assert r.returncode < 0, (r.returncode, r.stderr[-2000:])


@pytest.mark.slow
def test_a_damaged_object_of_ones_own_whose_note_was_made_to_match_is_never_linked(cache, tmp_path):
    """The user's own cache: the servo's compiled update replaced with the garbage above and its note's SHA-256
    made to match. Its note has no valid stamp: the object is compiled again and replaced, said once, the run's
    bits the same; the next run loads the new one."""
    import hashlib

    folder, first = cache
    copy = tmp_path / "pneumanip"
    shutil.copytree(folder, copy)
    obj = next((copy / "native").glob("pneumanip.controllers.servo._update-*.o"))
    obj.write_bytes(GARBAGE)
    note = json.loads(obj.with_suffix(".json").read_text())
    note["sha256"] = hashlib.sha256(GARBAGE).hexdigest()
    obj.with_suffix(".json").write_text(json.dumps(note))
    got, err = _run(copy)  # a crash fails here
    assert got["x"] == first["x"]
    assert "pneumanip.controllers.servo._update" not in got["loaded"] and got["loaded"]  # the others loaded
    warnings = [line for line in err.splitlines() if "was not written by this user's pneumanip" in line]
    assert len(warnings) == 1 and str(obj) in warnings[0], err[-2000:]
    new = obj.read_bytes()
    assert new != GARBAGE and hashlib.sha256(new).hexdigest() == json.loads(obj.with_suffix(".json").read_text())[
        "sha256"]
    again, err = _run(copy)
    assert "pneumanip.controllers.servo._update" in again["loaded"] and again["x"] == first["x"]
    assert "warning" not in err, err[-2000:]


def test_a_cache_that_cannot_be_written_is_said_once(tmp_path):
    """A full disk (every temporary file refused with ENOSPC): each function compiled is not kept, the calls give
    numba's results and say so once for all of them."""
    full = ("import tempfile\n"
            "def refuse(*a, **k):\n"
            "    raise OSError(28, 'No space left on device')\n"
            "tempfile.mkstemp = refuse\n")
    got, err = _cases(tmp_path, tmp_path / "pneumanip", full + USE_CASES)
    a = np.arange(6.0).reshape(2, 3)
    assert got["total"][0] == sum(a[i, j] * (i + 1) for i in range(2) for j in range(3)) and got["loaded"] == []
    assert not list((tmp_path / "pneumanip").rglob("*.o"))
    warnings = [line for line in err.splitlines() if "cannot be written" in line]
    assert len(warnings) == 1 and warnings[0].startswith("pneumanip: warning: the cache "), err[-2000:]
