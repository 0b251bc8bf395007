"""Reading a recording back (tests, ``pneumanip plot``): entity paths, scalar series, body poses, static values
(a geom's mesh), properties.

A file still being written, or left without its footer by a killed process, reads up to its last
flushed chunk.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import rerun as rr

from pneumanip.recording._names import TIMELINE, entity_path


def _reader(path):
    from rerun.chunk import RrdReader

    if not Path(path).is_file():
        raise FileNotFoundError(f"no recording at {path}")
    return RrdReader(path)


def _abs(entity: str) -> str:
    return entity if entity.startswith("/") else "/" + entity


def read_entity_paths(path) -> list[str]:
    """Every entity path in the recording at ``path`` (without the leading ``/``), sorted."""
    return sorted({c.entity_path.lstrip("/") for c in _reader(path).stream()})


def _read_rows(path, entity: str, components: list[str], what: str) -> tuple[np.ndarray, list[np.ndarray]]:
    """``(t, [values])`` of ``components`` at ``entity``, sorted by ``sim_time``.

    One instance per row gives ``(nrow,)`` values (or ``(nrow, n)`` for vectors); ``k`` instances per row,
    the same in every row, ``(nrow, k)``.
    """
    import pyarrow as pa

    stream = _reader(path).stream().filter(content=_abs(entity), has_timeline=TIMELINE, components=components)
    ts, cols = [], [[] for _ in components]
    for chunk in stream:
        batch = chunk.to_record_batch()
        if any(c not in batch.schema.names for c in components):
            continue
        ts.append(batch.column(TIMELINE).cast("int64").to_numpy())
        for k, c in enumerate(components):
            col = batch.column(c)  # a list per row: one instance, or k of them
            rows = col.flatten()
            if len(rows) % max(len(col), 1) or len(set(col.value_lengths().to_pylist())) > 1:
                raise ValueError(f"entity {entity!r} holds a varying number of {c} per row")
            per_row = len(rows) // max(len(col), 1)
            if pa.types.is_fixed_size_list(rows.type):  # vectors, e.g. a translation
                cols[k].append(rows.flatten().to_numpy().astype(float).reshape(len(rows), -1))
            elif per_row == 1:
                cols[k].append(rows.to_numpy().astype(float))
            else:
                cols[k].append(rows.to_numpy().astype(float).reshape(len(col), per_row))
    if not ts:
        found = sorted({c.entity_path.lstrip("/") for c in _reader(path).stream().filter(
            has_timeline=TIMELINE, components=components[0])})
        raise ValueError(f"entity {entity!r} holds no {what} in {path}; entities that do: {', '.join(found) or 'none'}")
    t = np.concatenate(ts).astype(np.int64)
    order = np.argsort(t, kind="stable")
    return t[order] * 1e-9, [np.concatenate(c)[order] for c in cols]


def read_scalars(path, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """The scalar series logged at ``entity`` in the recording at ``path``.

    Args:
      path: an ``.rrd`` file (a finished one, or one still being written).
      entity: the entity path, e.g. ``"axes/x/position"``.

    Returns:
      ``(t, values)``: ``(nsample,)`` times on ``sim_time`` in s, sorted, and
      the ``(nsample,)`` values (``(nsample, k)`` for an entity of ``k`` series, e.g. the
      ``display/`` ones).

    Raises:
      ValueError: ``entity`` holds no scalars; the message lists the entities that do.
    """
    t, (v,) = _read_rows(path, entity, ["Scalars:scalars"], "scalars")
    return t, v


def read_poses(path, body: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The world poses of ``body`` (entity ``world/<body>``) in the recording at ``path``.

    Returns:
      ``(t, translation, quaternion)``: ``(nframe,)`` times in s, ``(nframe x 3)``
      positions in m and ``(nframe x 4)`` quaternions in rerun's order (x, y, z, w);
      rerun stores both as float32.

    Raises:
      ValueError: the body has no poses on ``sim_time`` (e.g. it is welded to the world).
    """
    t, (p, q) = _read_rows(path, entity_path("world", body), ["Transform3D:translation", "Transform3D:quaternion"],
                           "poses")
    return t, p, q


def read_static(path, entity: str, components: list[str]) -> list[np.ndarray]:
    """The static values of ``components`` at ``entity`` (e.g. ``"Mesh3D:vertex_positions"``), each as an array
    of its instances (``(n, 3)`` for vectors); the last logged value where one was logged twice.

    Raises:
      ValueError: ``entity`` holds no static value of one of them.
    """
    out = {}
    for chunk in _reader(path).stream().filter(content=_abs(entity), is_static=True):
        batch = chunk.to_record_batch()
        for c in components:
            if c in batch.schema.names:
                col = batch.column(c)
                rows = col[len(col) - 1].values  # the last row's instances
                out[c] = (rows.flatten().to_numpy(zero_copy_only=False).reshape(len(rows), -1)
                          if hasattr(rows, "flatten") else rows.to_numpy(zero_copy_only=False))
    missing = [c for c in components if c not in out]
    if missing:
        raise ValueError(f"entity {entity!r} holds no static {', '.join(missing)} in {path}")
    return [out[c] for c in components]


def read_properties(path, name: str) -> dict:
    """The recording property ``name`` (e.g. ``"parameters"``, ``"run"``) as ``{field: value}``.

    Single values come back as Python scalars, lists as lists.
    """
    entity = "/__properties/" + rr.escape_entity_path_part(name)
    out = {}
    for chunk in _reader(path).stream().filter(content=entity, is_static=True):
        batch = chunk.to_record_batch()
        for field, col in zip(batch.schema, batch.columns, strict=True):
            meta = field.metadata or {}
            if meta.get(b"rerun:kind") != b"data":
                continue
            key = field.name.split(":", 1)[1] if ":" in field.name else field.name
            value = col[len(col) - 1].as_py()
            out[key] = value[0] if isinstance(value, list) and len(value) == 1 else value
    if not out:
        raise ValueError(f"no recording property {name!r} in {path}")
    return out


def read_parameters(path) -> dict:
    """The run's parameters, ``{dotted path: value}``: numbers, bools and strings as such, tuples as lists,
    other values as their ``repr``."""
    prop = read_properties(path, "parameters")
    paths, values = prop["path"], prop["value"]
    paths, values = ([paths], [values]) if isinstance(paths, str) else (paths, values)
    return {p: json.loads(v) for p, v in zip(paths, values, strict=True)}


__all__ = ["read_entity_paths", "read_parameters", "read_poses", "read_properties", "read_scalars", "read_static"]
