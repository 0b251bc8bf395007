"""A sweep's results file: JSON lines, a header record first, one run per line, appended as runs finish.

The header (``{"pneumanip_results": 1, ...}``) holds what decides the runs' numbers: the scene,
controller, duration, every override as resolved, the seed, ``n``, the variations, a digest of the
planned runs and the versions of :data:`PINNED`. :class:`ResultsFile` writes it, and on ``--resume``
refuses a file whose header differs, naming the difference; it holds an exclusive lock on the file
while a sweep writes it. :class:`Summary` keeps, by run index, the metrics the sweep's percentiles
need. A file written before headers existed is still read by :func:`read_results`.
"""

import json
import os
from collections.abc import Callable

import numpy as np

from pneumanip.errors import ConfigError, OutputError
from pneumanip.params.config import get_path
from pneumanip.scenes.base import Scene

LOST = "ray task failed"
"""How an executor marks runs it lost (see pneumanip.sweep.cluster); a resume runs them again."""

HEADER = "pneumanip_results"
"""The key that marks a results file's header record (its first line); its value is the format version."""
FORMAT = 1
READS = (1,)
"""The results formats this version reads."""


PINNED = ("pneumanip", "mujoco", "numpy", "numba")
"""Packages whose versions decide the numbers a run produces (a results file's header holds them; a Ray
worker refuses a chunk when its versions differ from the driver's)."""


def _versions() -> dict[str, str]:
    """The installed version of each package in :data:`PINNED`."""
    import importlib.metadata

    out = {}
    for name in PINNED:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def plan_identity(runs) -> str:
    """A digest of the planned runs (index, seed, every sampled value), independent of how they are chunked."""
    if not hasattr(runs, "identity"):  # a list of run dicts: the same digest as the Plan they came from
        from pneumanip.sweep.plan import Plan

        runs = list(runs)
        n = max((r["index"] for r in runs), default=-1) + 1
        seeds = np.zeros(n, dtype=np.int64)
        paths = sorted(runs[0]["params"]) if runs else []
        samples = {p: np.zeros(n) for p in paths}
        for r in runs:
            seeds[r["index"]] = r["seed"]
            for p in paths:
                samples[p][r["index"]] = r["params"][p]
        runs = Plan(seeds, samples, np.array([r["index"] for r in runs], dtype=np.int64))
    return runs.identity()


def _jsonable(value):
    return json.loads(json.dumps(value))


def make_header(scene: Scene, *, controller: str | None, duration_s: float | None, overrides: dict | None,
                seed: int, n: int, vary: dict, runs, **extra) -> dict:
    """The header record of a results file: everything that decides its runs' numbers.

    ``overrides`` are stored as the values the parameter tree resolved them to (SI), so
    ``payload_kg=40kg`` and ``payload_kg=40`` are the same experiment; ``extra`` (the command
    line, the ``--set`` texts, the ``--params`` content) is stored as it is, for people.
    """
    cfg = scene.configure(overrides)
    resolved = {p: _jsonable(get_path(cfg, p)) for p in (overrides or {})}
    return {HEADER: FORMAT, "scene": scene.name, "controller": scene.check_controller(controller),
            "duration_s": float(scene.duration_s if duration_s is None else duration_s), "overrides": resolved,
            "seed": int(seed), "n": int(n),
            "variations": {p: [d.kind, *map(float, d.args)] for p, d in sorted(vary.items())},
            "plan": plan_identity(runs), "versions": _versions(), **_jsonable(extra)}


def _show(value) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, list) and value and isinstance(value[0], str):  # a distribution
        return f"{value[0]}:" + ":".join(f"{v:g}" for v in value[1:])
    return json.dumps(value)


def header_differences(scene: Scene, theirs: dict, mine: dict) -> list[str]:
    """What differs between a results file's header and this sweep's, as ``what: file X, now Y`` phrases."""
    out = []
    for key, flag in (("scene", "scene"), ("controller", "--controller"), ("duration_s", "--duration"),
                      ("seed", "--seed"), ("n", "--n")):
        if theirs.get(key) != mine[key]:
            out.append(f"{flag} {_show(theirs.get(key))} in the file, {_show(mine[key])} now")
    if out and theirs.get("scene") != mine["scene"]:
        return out
    tree = scene.tree()
    fo, mo = theirs.get("overrides") or {}, mine["overrides"]
    for path in sorted(set(fo) | set(mo)):
        try:
            default = _jsonable(get_path(tree, path))
        except ConfigError:
            default = None
        a, b = fo.get(path, default), mo.get(path, default)
        if a != b:
            out.append(f"{path}={_show(a)} in the file, {_show(b)} now (--set/--params)")
    fv, mv = theirs.get("variations") or {}, mine["variations"]
    for path in sorted(set(fv) | set(mv)):
        if fv.get(path) != mv.get(path):
            a = "not varied" if path not in fv else _show(fv[path])
            b = "not varied" if path not in mv else _show(mv[path])
            out.append(f"--vary {path} {a} in the file, {b} now")
    fver = theirs.get("versions") or {}
    for pkg, v in mine["versions"].items():
        if fver.get(pkg) != v:
            out.append(f"{pkg} {fver.get(pkg, 'unknown')} made the file, {v} is installed")
    if not out and theirs.get("plan") != mine["plan"]:
        out.append("the planned runs (seeds, sampled values) differ")
    return out


def check_format(header, what: str) -> None:
    """Raise unless results header ``header`` is of a format in :data:`READS`."""
    version = header.get(HEADER) if isinstance(header, dict) else None
    if isinstance(version, bool) or version not in READS:
        raise ConfigError(f"{what}: results format {_short(json.dumps(version))} is not one this pneumanip "
                          f"reads (formats: {', '.join(map(str, READS))})")


def _short(text: str, limit: int = 40) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _record(line: bytes, k: int, what: str, n: int | None = None) -> dict:
    """Line ``k`` of a results file as a run record, or ConfigError saying what is wrong with it."""
    try:
        rec = json.loads(line)
    except (ValueError, RecursionError):
        rec = None
        bad = "not JSON"
    else:
        bad = None
    if bad is None:
        if not isinstance(rec, dict):
            bad = f"a JSON {type(rec).__name__ if rec is not None else 'null'}, not a run record"
        elif isinstance(rec.get("index"), bool) or not isinstance(rec.get("index"), int) or rec["index"] < 0:
            bad = "a JSON object without a run index"
        elif n is not None and rec["index"] >= n:
            bad = f"run {rec['index']}, beyond the sweep's --n {n}"
        elif not isinstance(rec.get("params", {}), dict):
            bad = "a run record whose params are not an object"
    if bad:
        text = _short(line.decode("utf-8", "replace").strip())
        raise ConfigError(f"{what}: line {k} is {bad} ({text}); remove or repair that line")
    return rec


def _read(f, what: str, *, n: int | None = None, on_header: Callable[[dict | None], None] | None = None,
          on_record: Callable[[dict], None] | None = None):
    """Read a results file: ``on_header`` gets the header (None if the file has none) before any record,
    ``on_record`` each run record. Returns the byte offset where the complete lines end (a torn last
    line starts there)."""
    end, seen_header = 0, False
    for k, line in enumerate(f, 1):
        if not line.endswith(b"\n"):
            break  # torn: a run being written when the writer stopped
        end += len(line)
        if k == 1 and line.startswith(b'{"' + HEADER.encode()):
            try:
                header = json.loads(line)
            except ValueError:
                raise ConfigError(f"{what}: line 1 is a damaged header; start a new --out") from None
            check_format(header, what)
            seen_header = True
            if on_header:
                on_header(header)
            continue
        if not line.strip():
            continue
        if not seen_header:
            seen_header = True
            if on_header:
                on_header(None)
        rec = _record(line, k, what, n)
        if on_record:
            on_record(rec)
    return end


def scan_results(path: str, on_record: Callable[[dict], None], *, what: str | None = None) -> dict | None:
    """Read a results file, calling ``on_record`` with each run record as it is read (none is kept: the
    memory of a file of millions of runs stays bounded); returns its header (None for a file written before
    headers). Lines as :func:`read_results` reads them."""
    box = [None]
    with open(path, "rb") as f:
        _read(f, what or path, on_header=lambda h: box.__setitem__(0, h), on_record=on_record)
    return box[0]


def read_results(path: str, *, what: str | None = None) -> tuple[dict | None, list[dict]]:
    """The header (None for a file written before headers) and the run records of a results file.

    A torn last line (no newline: the writer was killed mid-line) is not a record; any other line
    that is not a run record raises ConfigError naming it.
    """
    box, records = [None], []
    with open(path, "rb") as f:
        _read(f, what or path, on_header=lambda h: box.__setitem__(0, h), on_record=records.append)
    return box[0], records


def _drop_torn_tail(path: str) -> None:
    """Cut a half-written last line (a sweep killed mid-write) so appends start on a fresh line."""
    if not os.path.exists(path):
        return
    with open(path, "rb+") as f:
        data = f.read()
        if data and not data.endswith(b"\n"):
            f.truncate(data.rfind(b"\n") + 1)


def check_resume(path: str, runs: list[dict]) -> None:
    """Refuse to resume a file whose finished runs were planned differently (seed, parameters)."""
    planned = {r["index"]: r for r in runs}
    _, records = read_results(path, what=f"--resume {path}")
    for rec in records:
        want = planned.get(rec["index"])
        if want is not None and (rec.get("seed") != want["seed"] or rec.get("params") != want["params"]):
            raise ConfigError(f"--resume {path}: run {rec['index']} was planned with another --seed, --n or --vary; "
                              "resume with the sweep's own arguments")


def done_indices(path: str) -> set[int]:
    """Indices already in an output file (its header and a torn last line are not runs).

    A run whose executor lost it (a Ray task that failed after its retries) is
    not done: ``--resume`` runs it again. A diverged simulation is a result.
    """
    if not path or not os.path.exists(path):
        return set()
    done: set[int] = set()
    for rec in read_results(path)[1]:
        (done.discard if str(rec.get("error", "")).startswith(LOST) else done.add)(rec["index"])
    return done


class ResultsFile:
    """A sweep's results file, open for appending, locked against other sweeps, with its header.

    Opening it creates the file with ``header`` as its first line, or (``resume``) checks the
    header of the one there against ``header``, then each of its finished runs against the plan
    (``done``: their indices; ``on_record`` gets each). An exclusive ``flock`` is held until
    :meth:`close`, so a second sweep on the same file is refused instead of running every run
    again. Raises ConfigError (nothing written) on a header that differs, a file without one, a
    malformed line or a lock held.

    Args:
      path: the file.
      header: :func:`make_header` of this sweep.
      scene: the scene (to compare parameters against its defaults).
      runs: the sweep's planned runs (a :class:`~pneumanip.sweep.runner.Plan`, or the list of all of them by index).
      resume: continue an existing file; else the file must not exist.
      on_record: called with each finished run read from the file.
      what: the option named in messages.
    """

    def __init__(self, path: str, header: dict, scene: Scene, runs, *, resume: bool,
                 on_record: Callable[[dict], None] | None = None, what: str = "--out"):
        import fcntl
        import stat

        self.path, self.what, self.header = path, what, header
        self.done = np.zeros(header["n"], dtype=bool)  # by run index: finished (a lost run is not)
        self.written = 0
        self._f = None
        existed = os.path.lexists(path)
        if existed and not resume:
            raise ConfigError(f"{what} {path} exists; pass --resume to continue it, or choose another file")
        if existed and not stat.S_ISREG(os.stat(path).st_mode):
            raise ConfigError(f"{what} {path}: not a regular file; results are appended to a file and read back "
                              "by --resume")
        flags = os.O_RDWR | os.O_CREAT | os.O_APPEND | getattr(os, "O_CLOEXEC", 0)
        try:
            fd = os.open(path, flags | (0 if existed else os.O_EXCL), 0o666)
        except OSError as exc:
            raise ConfigError(f"{what} {path}: cannot open it ({exc.strerror})") from None
        self.created = not existed
        self._f = os.fdopen(fd, "a+b")
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise ConfigError(f"{what} {path} is in use by another pneumanip sweep (locked); wait for it to "
                                  "finish, or choose another file") from None
            st = os.fstat(fd)
            self._identity = (st.st_dev, st.st_ino)
            self._open(scene, runs, on_record)
        except BaseException:
            self.close(remove_if_empty=True)
            raise

    def _open(self, scene: Scene, runs, on_record) -> None:
        f, what = self._f, f"--resume {self.path}"
        size = f.seek(0, os.SEEK_END)
        if not size:
            self._f.write((json.dumps(self.header) + "\n").encode())
            self._f.flush()
            return

        def on_header(theirs):
            if theirs is None:
                raise ConfigError(f"{what}: the file has no pneumanip header (it was written before results files "
                                  "carried their provenance), so it cannot be checked against this sweep; start a "
                                  "new --out")
            diff = header_differences(scene, theirs, self.header)
            if diff:
                raise ConfigError(f"{what}: the file was made by another sweep: {'; '.join(diff)}; resume with the "
                                  "sweep's own arguments")

        def take(rec):
            i = rec["index"]
            want = runs.by_index(i) if hasattr(runs, "by_index") else runs[i]
            if rec.get("seed") != want["seed"] or rec.get("params") != want["params"]:
                raise ConfigError(f"{what}: run {i} was planned with another --seed, --n or --vary; resume with "
                                  "the sweep's own arguments")
            if str(rec.get("error", "")).startswith(LOST):
                self.done[i] = False  # lost by an executor: run again
            else:
                self.done[i] = True
            if on_record:
                on_record(rec)

        f.seek(0)
        end = _read(f, what, n=self.header["n"], on_header=on_header, on_record=take)
        if end < size:  # cut a torn last line, so appends start on a fresh line
            f.truncate(end)
        if end == 0:  # nothing but a torn line: nothing had finished, start the file anew
            self._f.write((json.dumps(self.header) + "\n").encode())
            self._f.flush()

    def write(self, records: list[dict]) -> None:
        """Append ``records`` and flush them (a killed sweep keeps every run this returned for).

        Raises:
          OutputError: the file could not be written (disk full, a size limit); what was flushed before
            stays, a torn last line is cut by the next ``--resume``.
        """
        try:
            self._f.write(b"".join((json.dumps(r) + "\n").encode() for r in records))
            self._f.flush()
        except OSError as exc:
            raise OutputError(f"cannot write {self.what} {self.path} ({exc.strerror or exc})") from None
        self.written += len(records)

    def replaced(self) -> bool:
        """Whether the path no longer names the file this object writes (deleted or replaced)."""
        try:
            st = os.stat(self.path)
        except OSError:
            return True
        return (st.st_dev, st.st_ino) != self._identity

    def close(self, *, remove_if_empty: bool = False) -> None:
        """Release the lock and close; ``remove_if_empty``: remove a file this object created that holds no run."""
        if self._f is None:
            return
        try:
            if remove_if_empty and self.created and self.written == 0 and not self.replaced():
                os.unlink(self.path)
        finally:
            try:
                self._f.close()
            except OSError:
                pass
            self._f = None


__all__ = ["LOST", "PINNED", "ResultsFile", "check_resume", "done_indices", "make_header",
           "read_results", "scan_results"]
