"""MJCF geoms as rerun primitives (boxes, planes as slabs sized to the machine, spheres, ellipsoids, capsules,
cylinders, meshes as MuJoCo compiled them), the machine's bounding box and a camera that frames it."""

from __future__ import annotations

import mujoco
import numpy as np
import rerun as rr

from pneumanip.recording._names import entity_path, xyzw

GEOM_GROUPS_SHOWN = 3
"""MuJoCo's viewer shows geom groups 0-2 by default; 3-5 are usually collision geoms."""
_PLANE_THICKNESS_M = 0.002
FLOOR_MARGIN = 0.25
"""How far an infinite floor reaches beyond the machine, as a fraction of the machine's largest horizontal size."""


def _rgba8(rgba) -> np.ndarray:
    return np.round(np.clip(np.asarray(rgba, float), 0.0, 1.0) * 255).astype(np.uint8)


def geom_colour(model: mujoco.MjModel, g: int) -> np.ndarray:
    """The geom's RGBA as MuJoCo draws it, textures averaged to one colour."""
    rgba = np.array(model.geom_rgba[g], float)
    mat = int(model.geom_matid[g])
    # MuJoCo's renderer uses the material's colour when the geom's is left at the default
    if mat >= 0 and np.allclose(rgba, (0.5, 0.5, 0.5, 1.0)):
        rgba = np.array(model.mat_rgba[mat], float)
        tex = int(model.mat_texid[mat, int(mujoco.mjtTextureRole.mjTEXROLE_RGB)])
        if tex >= 0 and model.tex_nchannel[tex] >= 3:
            n = int(model.tex_width[tex] * model.tex_height[tex] * model.tex_nchannel[tex])
            data = model.tex_data[model.tex_adr[tex] : model.tex_adr[tex] + n].reshape(-1, model.tex_nchannel[tex])
            rgba[:3] *= data[:, :3].mean(axis=0) / 255.0
    return _rgba8(rgba)


def geom_primitive(model: mujoco.MjModel, g: int, floor=None):
    """The rerun archetype drawing geom ``g`` in its own frame, or None for types not drawn.

    ``floor``: ``(centre, half_sizes)`` in the world's x-y of an infinite plane's slab (a plane with
    a size of 0), from :func:`floor_under`; without it such a plane is drawn ``2 extent`` wide.
    """
    size = model.geom_size[g]
    colour = [geom_colour(model, g)]
    solid = rr.components.FillMode.Solid
    kind = model.geom_type[g]
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], colors=colour, fill_mode=solid)
    if kind == mujoco.mjtGeom.mjGEOM_PLANE:
        # a plane is infinite where its size is 0; draw it as a thin slab, top face at z = 0, under the machine
        h = _PLANE_THICKNESS_M / 2
        centre, half = np.zeros(2), np.full(2, 2.0 * float(model.stat.extent))
        if floor is not None and model.geom_bodyid[g] == 0:
            # the plane's frame is fixed in the world: the machine's centre in it
            rot = np.empty(9)
            mujoco.mju_quat2Mat(rot, model.geom_quat[g])
            local = rot.reshape(3, 3).T @ (np.array([*floor[0], 0.0]) - model.geom_pos[g])
            centre, half = local[:2], np.asarray(floor[1], float)
        hx, hy = (float(s) if s > 0 else float(e) for s, e in zip(size[:2], half, strict=True))
        cx, cy = (0.0 if s > 0 else float(c) for s, c in zip(size[:2], centre, strict=True))
        return rr.Boxes3D(half_sizes=[[hx, hy, h]], centers=[[cx, cy, -h]], colors=colour, fill_mode=solid)
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=colour, fill_mode=solid)
    if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[size], colors=colour, fill_mode=solid)
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        # MuJoCo's capsule is centred; rerun's runs from the origin along +z
        return rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], translations=[[0, 0, -size[1]]], colors=colour)
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=colour, fill_mode=solid)
    if kind == mujoco.mjtGeom.mjGEOM_MESH:
        vertices, faces = mesh_arrays(model, int(model.geom_dataid[g]))
        return rr.Mesh3D(vertex_positions=vertices, triangle_indices=faces,
                         vertex_normals=vertex_normals(vertices, faces), albedo_factor=colour[0])
    # height fields and SDFs are not drawn: none of the package's models has one
    return None


def mesh_arrays(model: mujoco.MjModel, mesh: int) -> tuple[np.ndarray, np.ndarray]:
    """``(vertices, faces)`` of compiled mesh ``mesh``: ``(nvert x 3)`` m in the frame of every geom using it,
    ``(nface x 3)`` indices into them.

    MuJoCo compiles the asset's ``scale`` into the vertices and moves them to the mesh's own frame (its centre
    of mass and principal axes: ``mesh_pos``, ``mesh_quat``), folding that offset into each such geom's
    ``geom_pos`` and ``geom_quat``; so the vertices are drawn as they are, in the geom's frame.
    """
    v0, nv = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
    f0, nf = int(model.mesh_faceadr[mesh]), int(model.mesh_facenum[mesh])
    return model.mesh_vert[v0 : v0 + nv], model.mesh_face[f0 : f0 + nf].astype(np.uint32)


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``(nvert x 3)`` unit normals: the area-weighted mean of the normals of the faces around each vertex."""
    v = np.asarray(vertices, float)
    a, b, c = (v[faces[:, k]] for k in range(3))
    face_normal = np.cross(b - a, c - a)  # length: twice the face's area
    n = np.zeros_like(v)
    for k in range(3):
        np.add.at(n, faces[:, k], face_normal)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, norm, out=np.tile([0.0, 0.0, 1.0], (len(v), 1)), where=norm > 0).astype(np.float32)


def body_names(model: mujoco.MjModel) -> list[str]:
    """Every body's name, ``body_<b>`` for unnamed ones."""
    return [model.body(b).name or f"body_{b}" for b in range(model.nbody)]


def drawn(model: mujoco.MjModel, g: int) -> bool:
    """Whether geom ``g`` is drawn: groups 0-2, not transparent."""
    return model.geom_group[g] < GEOM_GROUPS_SHOWN and model.geom_rgba[g, 3] > 0


def static_geoms(model: mujoco.MjModel, names: list[str], floor=None):
    """``(path, pose, primitive)`` of every geom drawn (groups 0-2, not transparent), posed in its body.

    ``names`` are the body names (:func:`body_names`); the path is ``world/<body>/<geom>``;
    ``floor`` sizes infinite planes (:func:`geom_primitive`).
    """
    for g in range(model.ngeom):
        if not drawn(model, g):
            continue
        prim = geom_primitive(model, g, floor)
        if prim is None:
            continue
        b = int(model.geom_bodyid[g])
        pose = rr.Transform3D(translation=model.geom_pos[g], quaternion=xyzw(model.geom_quat[g]))
        yield entity_path("world", names[b], model.geom(g).name or f"geom_{g}"), pose, prim


def machine_bounds(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)``: the world-aligned box around every geom drawn but planes, at ``data``'s kinematics, m.

    Boxes, cylinders, capsules and ellipsoids are bounded exactly or by their oriented box, spheres by
    their radius, meshes by their vertices; ``data`` must hold ``mj_kinematics`` of the pose to bound.
    """
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for g in range(model.ngeom):
        kind = model.geom_type[g]
        if not drawn(model, g) or kind == mujoco.mjtGeom.mjGEOM_PLANE:
            continue
        size = model.geom_size[g]
        if kind == mujoco.mjtGeom.mjGEOM_MESH:  # exactly: its vertices, posed
            vertices = mesh_arrays(model, int(model.geom_dataid[g]))[0]
            world = data.geom_xpos[g] + vertices @ data.geom_xmat[g].reshape(3, 3).T
            lo, hi = np.minimum(lo, world.min(axis=0)), np.maximum(hi, world.max(axis=0))
            continue
        if kind == mujoco.mjtGeom.mjGEOM_BOX or kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
            local = size
        elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
            local = np.array([size[0], size[0], size[1]])
        elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            local = np.array([size[0], size[0], size[1] + size[0]])
        elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
            local = np.full(3, size[0])
        else:  # height fields and the rest: their bounding sphere
            local = np.full(3, model.geom_rbound[g])
        half = np.abs(data.geom_xmat[g].reshape(3, 3)) @ local
        lo = np.minimum(lo, data.geom_xpos[g] - half)
        hi = np.maximum(hi, data.geom_xpos[g] + half)
    if not np.all(np.isfinite(lo)):  # nothing but planes: the model's own statistic
        c, e = np.asarray(model.stat.center, float), float(model.stat.extent)
        return c - e / 2, c + e / 2
    return lo, hi


def floor_under(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """``(centre, half_sizes)`` in world x-y of a floor slab reaching :data:`FLOOR_MARGIN` beyond the machine."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    margin = FLOOR_MARGIN * float(np.max(hi[:2] - lo[:2]))
    return (lo[:2] + hi[:2]) / 2, (hi[:2] - lo[:2]) / 2 + margin


def framing_camera(lo, hi, azimuth_deg: float, elevation_deg: float, *, fovy_deg: float = 45.0,
                   aspect: float = 1.0, fill: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """``(position, look_target)`` of a camera looking at the box ``lo``-``hi`` from MuJoCo's free-camera angles.

    The direction is MuJoCo's (``<visual><global azimuth elevation>``: forward is
    ``(cos el cos az, cos el sin az, sin el)``, z up); the distance is the least at which every
    corner of the box lies inside ``fill`` of a view ``fovy_deg`` high and ``aspect`` times as wide.
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    forward = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    target = (lo + hi) / 2
    ty = fill * np.tan(np.radians(fovy_deg) / 2)
    tx = ty * aspect
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]) - target
    # a corner at c is inside when |c.up| <= (d + c.forward) ty and |c.right| <= (d + c.forward) tx
    depth = corners @ forward
    d = max(float(np.max(np.abs(corners @ up) / ty - depth)), float(np.max(np.abs(corners @ right) / tx - depth)))
    return target - d * forward, target
