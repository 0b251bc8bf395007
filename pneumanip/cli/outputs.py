"""Outputs that may fail: files checked before anything runs, recorders whose failures name their
option, atomic writes, and a stdout that is closed or full."""

import argparse
import contextlib
import errno
import os
import sys

from pneumanip.errors import ConfigError

EXIT_FAILED = 1
EXIT_PIPE = 128 + 13  # stdout closed by its reader, as a shell reports a process SIGPIPE ended


def check_writable(path: str, what: str, *, regular: bool = False) -> None:
    """Refuse, before anything runs, an output ``path`` that cannot be written, or is a symbolic link (one
    outside ``/dev``, whose ``/dev/stdout`` is one): an output is not written through a link.

    Args:
      regular: the file is read back or replaced (a results file, tune's output): it must be a
        regular file. Otherwise a character device (``/dev/null``) is accepted; a FIFO never is
        (opening it would wait for a reader).
    """
    import stat

    if path.endswith(("/", os.sep)) or os.path.isdir(path):
        example = {"--rrd": "run.rrd", "--trace": "trace.csv"}.get(what, "out.json" if regular else "out")
        raise ConfigError(f"{what} {path}: names a directory; give a file name, e.g. {os.path.join(path, example)}")
    d = os.path.dirname(os.path.abspath(path)) or "."
    if not os.path.isdir(d):
        raise ConfigError(f"{what} {path}: directory {d} does not exist")
    if os.path.islink(path) and not os.path.abspath(path).startswith("/dev/"):
        target = os.readlink(path)  # a long one by its end: the file's name, not its folders
        target = target if len(target) <= 80 else "..." + target[-77:]
        raise ConfigError(f"{what} {path}: is a symbolic link (to {target}); an output is not "
                          "written through a link: give the file itself or a new name")
    if os.path.lexists(path):
        try:
            mode = os.stat(path).st_mode
        except OSError as exc:
            raise ConfigError(f"{what} {path}: cannot use it ({exc.strerror})") from None
        if stat.S_ISFIFO(mode) or stat.S_ISSOCK(mode):
            raise ConfigError(f"{what} {path}: is a FIFO or socket; give a regular file")
        if regular and not stat.S_ISREG(mode):
            raise ConfigError(f"{what} {path}: not a regular file; {what} is written to a file and read back")
        try:  # the real answer (root passes os.access): open for appending, write nothing
            open(path, "ab").close()
        except OSError as exc:
            raise ConfigError(f"{what} {path}: cannot write to it ({exc.strerror})") from None
        if regular and not os.access(d, os.W_OK):
            raise ConfigError(f"{what} {path}: directory {d} is not writable")
    elif not os.access(d, os.W_OK):
        raise ConfigError(f"{what} {path}: directory {d} is not writable")


class OutputFile(argparse.Action):
    """An argparse action for an output file's option: the file once; a second one is refused (the last would
    win silently)."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, **kwargs)
        self.given: str | None = None

    def __call__(self, parser, namespace, values, option_string=None):
        if self.given is not None:
            raise ConfigError(f"{option_string} is given twice ({self.given}, {values}); give one file (allowed: "
                              "each output option once)")
        self.given = values
        setattr(namespace, self.dest, values)


def check_distinct(outputs: dict[str, str | None], inputs: dict[str, str | None] | None = None) -> None:
    """Refuse two output options (option -> path; None: not given) that name one file, however written
    (``X`` and ``./X``, a symbolic link): the later would overwrite the earlier; nor an output that names one
    of the ``inputs`` (option -> path), which it would overwrite; nor an output that is the standard output
    (``/dev/stdout``, or the file it is redirected to), where the command prints its results."""
    seen: dict[str, str] = {os.path.realpath(path): f"{what} {path}" for what, path in (inputs or {}).items() if path}
    for what, path in outputs.items():
        if not path or path == os.devnull:
            continue
        if _is_stdout(path):
            raise ConfigError(f"{what} {path} is the standard output, where the command prints its results: the two "
                              "would mix (allowed: a file of its own)")
        key = os.path.realpath(path)
        if key in seen:
            raise ConfigError(f"{seen[key]} and {what} {path} name one file ({key}): one would overwrite the "
                              "other (allowed: a file of its own for each output)")
        seen[key] = f"{what} {path}"


def _is_stdout(path: str) -> bool:
    """Whether ``path`` is the file the standard output writes to."""
    try:
        out, st = os.fstat(1), os.stat(path)
    except (OSError, ValueError):
        return False  # no standard output, or no such file yet
    return (out.st_dev, out.st_ino) == (st.st_dev, st.st_ino)


class NamedOutput:
    """A recorder whose write failures name its option: ``OutputError("cannot write --rrd run.rrd (No space
    left on device)")`` from whatever the recorder raised (an ``OSError``, rerun's ``RuntimeError``)."""

    def __init__(self, recorder, what: str, path: str | None = None):
        self.recorder, self.what, self.path = recorder, what, path

    def _why(self, fallback: str) -> str:
        """The likely reason a file stopped growing (rerun logs the error; Python gets none)."""
        import resource

        try:
            limit = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
            if limit != resource.RLIM_INFINITY and os.path.getsize(self.path) >= limit:
                return "File too large"
            st = os.statvfs(os.path.dirname(os.path.abspath(self.path)))
            if st.f_bavail * st.f_frsize < 1 << 20:
                return "No space left on device"
        except (OSError, TypeError, ValueError):
            pass
        return fallback

    def _call(self, method: str, kw: dict):
        import re

        from pneumanip.errors import OutputError, PneumanipError

        try:
            return getattr(self.recorder, method)(**kw)
        except OSError as exc:
            why = exc.strerror or (self._why(str(exc)) if self.path else str(exc))
            raise OutputError(f"cannot write {self.what} ({why})") from None
        except RuntimeError as exc:
            if isinstance(exc, PneumanipError):
                raise
            text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            m = re.search(r"Failed to write: (.*?)(?: \(os error \d+\))?$", text)
            raise OutputError(f"cannot write {self.what} ({m.group(1) if m else text})") from None

    def start(self, **kw):
        return self._call("start", kw)

    def log(self, **kw):
        return self._call("log", kw)

    def close(self):
        return self._call("close", {})


def write_atomic(path: str, text: str) -> None:
    """Write ``text`` to ``path`` atomically: a temporary file beside it, synced, then renamed over it.

    A failed write (disk full, a file size limit) leaves an older ``path`` as it was and no temporary file.
    """
    import tempfile

    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=d, prefix=f".{os.path.basename(path)}.", suffix=".tmp")
    try:
        try:
            mode = os.stat(path).st_mode & 0o7777
        except OSError:
            umask = os.umask(0)
            os.umask(umask)
            mode = 0o666 & ~umask
        os.fchmod(fd, mode)
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


class StdoutError(OSError):
    """Standard output could not be written (full, or a failing device)."""


class GuardedStdout:
    """``sys.stdout`` whose write failures, except a closed pipe, are :class:`StdoutError`: the message can
    then say that stdout failed, not some file."""

    def __init__(self, stream):
        self._stream = stream

    def _guard(self, method: str, *args):
        if self._stream is None:  # the process was started with stdout closed (`pneumanip ... >&-`)
            raise StdoutError(errno.EBADF, "it is closed")
        try:
            return getattr(self._stream, method)(*args)
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise StdoutError(exc.errno, exc.strerror) from None

    def write(self, text):
        return self._guard("write", text)

    def flush(self):
        return self._guard("flush")

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _stdout_to_devnull() -> None:
    """Point stdout at /dev/null, so that the interpreter's own flush at exit has nothing to fail on."""
    with contextlib.suppress(OSError, ValueError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)


def finish(code: int, *, console: bool = False) -> int:
    """Flush stdout and turn its failure into the exit status: a reader that went away (EPIPE) quietly
    141, a full or failing stdout one line and 1. ``console``: the process ends here; if a recording
    could not be closed (rerun cannot release a failed file), end it at once."""
    try:
        if sys.stdout is not None:  # None: started with stdout closed, said by the first write
            sys.stdout.flush()
    except BrokenPipeError:
        _stdout_to_devnull()
        code = code or EXIT_PIPE
    except OSError as exc:  # full (/dev/full) or failing
        _stdout_to_devnull()
        print(f"pneumanip: cannot write to stdout ({exc.strerror or exc})", file=sys.stderr)
        code = code or EXIT_FAILED
    else:
        if code == EXIT_PIPE:
            _stdout_to_devnull()
    recorder = sys.modules.get("pneumanip.recording.recorder")
    if console and recorder is not None and recorder.abandoned_streams():
        with contextlib.suppress(OSError):
            sys.stderr.flush()
        os._exit(code)
    return code
