"""Run a sweep's chunks as Ray tasks, on this machine or on a cluster.

:func:`ray_executor` returns an executor for :func:`pneumanip.sweep.runner.sweep`:
each chunk of planned runs becomes one Ray task, which builds the scene by
name in the worker and calls :func:`pneumanip.sweep.runner.run_chunk` with one
thread. What travels to a worker is the scene's name, the chunk's planned run
dicts (``index``, ``seed``, ``params``), the controller, duration and
overrides; the parameters and seeds were drawn by :func:`~pneumanip.sweep.runner.plan`
before the split, so the results equal the local executor's bit for bit.

Results are yielded chunk by chunk as tasks finish (in any order). A task that
still fails after its retries yields its runs as failed results, so one lost
worker never ends the sweep. Ray is an optional dependency (the ``cluster``
extra); this module imports it only when :func:`ray_executor` is called.
"""

import logging
import os
import re
import socket
from collections.abc import Callable, Iterator

from pneumanip.errors import ConfigError

INSTALL_HINT = "--executor ray needs Ray: pip install -e '.[cluster]'"

Executor = Callable[..., Iterator[list[dict]]]
IN_FLIGHT_PER_CPU = 4
"""Chunks submitted ahead per CPU of the cluster."""


def _versions() -> dict[str, str]:
    """The installed version of each package whose version decides the numbers
    (:data:`pneumanip.sweep.results.PINNED`); a worker refuses a chunk when they differ from the driver's."""
    from pneumanip.sweep.results import _versions as installed

    return installed()


def _failed(runs: list[dict], error: str) -> list[dict]:
    """``runs`` recorded as failed with ``error``, in the format of :func:`pneumanip.sweep.runner.run_chunk`."""
    return [{"index": r["index"], "seed": r["seed"], "params": r["params"], "failed": True, "error": error}
            for r in runs]


def _run_chunk_task(scene_name: str, runs: list[dict], controller: str | None, duration_s: float | None,
                    overrides: dict | None, driver_versions: dict[str, str]) -> list[dict]:
    """The body of one Ray task: run one chunk in this process with one thread.

    Args:
      scene_name: the scene, built here with :func:`pneumanip.scenes.get_scene`.
      runs: planned runs (``index``, ``seed``, ``params``), from :func:`pneumanip.sweep.runner.plan`.
      controller, duration_s, overrides: as for :func:`pneumanip.sweep.runner.run_chunk`.
      driver_versions: :func:`_versions` on the driver; on a mismatch the runs are
        returned as failed (not retried: a retry would meet the same versions).

    Returns:
      One result dict per run, as :func:`pneumanip.sweep.runner.run_chunk` returns them.
    """
    mine = _versions()
    diff = [f"{p} {mine.get(p)} (driver {v})" for p, v in driver_versions.items() if mine.get(p) != v]
    if diff:
        return _failed(runs, f"worker {socket.gethostname()} has {', '.join(diff)}; install the driver's versions")
    from pneumanip.scenes import get_scene
    from pneumanip.sweep.runner import run_chunk

    return run_chunk(get_scene(scene_name), runs, controller=controller, duration_s=duration_s,
                     overrides=overrides, nthread=1)


def _cpu_count() -> int:
    """The cores this process may use (the affinity mask where there is one)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def _error_text(exc: BaseException, max_retries: int) -> str:
    """One line saying why a task failed: the worker's exception when there is one, else Ray's."""
    cause = getattr(exc, "cause", None)
    inner = cause if isinstance(cause, BaseException) else exc
    text = str(inner).strip().splitlines()
    detail = f"{type(inner).__name__}: {text[0]}" if text else type(inner).__name__
    return f"ray task failed after {max_retries} retries: {detail}"


def _probe(address: str, timeout_s: float = 5.0) -> None:
    """Raise unless ``HOST:PORT`` (or ``ray://HOST:PORT``) accepts a TCP connection within ``timeout_s``.

    Ray itself keeps retrying an unreachable head for many minutes; this says at once what is wrong.
    Other forms (``auto``) are left to Ray.
    """
    m = re.fullmatch(r"(?:ray://)?\[?([^\[\]]+?)\]?:(\d+)", address.strip())
    if m is None:
        return
    host, port = m.group(1), int(m.group(2))
    try:
        socket.create_connection((host, port), timeout=timeout_s).close()
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ConfigError(f"--address {address}: nothing answers at {host}:{port} ({reason}); "
                          "is `ray start --head` running there?") from None


def ray_executor(address: str | None = None, *, num_cpus: int | None = None, max_retries: int = 3) -> Executor:
    """An executor for :func:`pneumanip.sweep.runner.sweep` that runs each chunk as a Ray task.

    Connects to Ray now, so a missing Ray or an unreachable cluster is reported
    before the sweep writes anything. If Ray is already initialised in this
    process it is used as it is (an ``address`` is still checked to answer).

    Args:
      address: a running cluster (``HEAD:6379``, or ``auto`` for the cluster this
        machine has joined); None starts a local Ray instance for this process.
      num_cpus: cores of the local instance (default: this machine's); only with ``address=None``.
      max_retries: how often a task is retried after its worker died or raised.

    Returns:
      ``executor(scene_name, chunks, *, controller, duration_s, overrides)``, yielding the
      result list of each chunk as it finishes, in any order.

    Raises:
      ConfigError: Ray is not installed, the arguments are invalid, or the cluster is unreachable.
    """
    try:
        import ray
    except ImportError:
        raise ConfigError(INSTALL_HINT) from None
    if num_cpus is not None and (isinstance(num_cpus, bool) or not isinstance(num_cpus, int) or num_cpus < 1):
        raise ConfigError(f"num_cpus must be a positive integer, got {num_cpus!r}")
    if num_cpus is not None and address is not None:
        raise ConfigError(f"num_cpus={num_cpus} applies to a local Ray instance only; the cluster at "
                          f"{address!r} has its own (set them with `ray start --num-cpus`)")
    if isinstance(max_retries, bool) or not isinstance(max_retries, int) or max_retries < 0:
        raise ConfigError(f"max_retries must be an integer >= 0, got {max_retries!r}")
    if address is not None:
        _probe(address)
    if not ray.is_initialized():
        quiet = {"include_dashboard": False, "log_to_driver": False, "logging_level": logging.ERROR}
        if address is None:
            ray.init(address="local", num_cpus=num_cpus or _cpu_count(), **quiet)
        else:
            try:
                ray.init(address=address, **quiet)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
                raise ConfigError(f"--address {address}: cannot connect to a Ray cluster ({first})") from None
    task = ray.remote(num_cpus=1, max_retries=max_retries, retry_exceptions=True)(_run_chunk_task)
    versions = _versions()

    def executor(scene_name: str, chunks, *, controller: str | None = None,
                 duration_s: float | None = None, overrides: dict | None = None) -> Iterator[list[dict]]:
        """Submit the chunks (at most :data:`IN_FLIGHT_PER_CPU` per CPU of the cluster at a time, so that a
        sweep of millions of runs is not all in the object store at once); yield each chunk's results as
        its task finishes."""
        source = iter(chunks)
        limit = max(2, IN_FLIGHT_PER_CPU * int(ray.cluster_resources().get("CPU", 1)))
        pending: dict = {}

        def submit():
            while len(pending) < limit:
                c = next(source, None)
                if c is None:
                    return
                pending[task.remote(scene_name, c, controller, duration_s, overrides, versions)] = c

        try:
            submit()
            while pending:
                # wait for one to be done, half a second at a time (the driver's signal handlers run between)
                refs = list(pending)
                if not ray.wait(refs, num_returns=1, timeout=0.5)[0]:
                    continue
                ready, _ = ray.wait(refs, num_returns=len(refs), timeout=0)  # take every one that is
                for ref in ready:
                    runs = pending.pop(ref)
                    try:
                        recs = ray.get(ref)
                    except ray.exceptions.RayError as exc:
                        recs = _failed(runs, _error_text(exc, max_retries))
                    yield recs
                submit()
        finally:  # interrupted or closed early: do not leave the cluster busy
            for ref in pending:
                ray.cancel(ref, force=True)

    return executor


def shutdown() -> None:
    """Shut down this process' Ray connection (and a local instance it started); for tests."""
    try:
        import ray
    except ImportError:
        return
    if ray.is_initialized():
        ray.shutdown()


__all__ = ["INSTALL_HINT", "ray_executor", "shutdown"]
