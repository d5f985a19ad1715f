"""Evaluated meshes -> triangle arrays (positions, corner normals, material indices).

Everything goes through `foreach_get` into preallocated numpy arrays; there is no Python loop
over vertices, corners or triangles. Per mesh:

    tri_loops  (T·3,) int32   corners of mesh.loop_triangles (the evaluated triangulation)
    corner_v   (L,)   int32   vertex of each corner (attribute ".corner_vert")
    co         (V·3,) float32 vertex positions (object space, attribute "position")
    cn         (L·3,) float32 mesh.corner_normals (Blender 4.1+): smooth, flat, sharp edges,
                              auto smooth and custom normals all resolved by Blender
    mat_index  (T,)   int32   material slot index of each triangle (face attribute
                              "material_index" through mesh.loop_triangle_polygons)

Before any of Blender's lazily built caches (loop_triangles, corner_normals) is touched, the
topology is range-checked (`check_topology`): a damaged file can hold face offsets or corner
indices past the end of their arrays, and Blender's triangulation would then read or allocate
out of bounds and take the whole process down. Such a mesh raises BadMesh (the exporter skips it
with a warning naming it).

An instance places the mesh with its matrix_world M: positions p·M₃ᵀ + t, normals n·M₃⁻¹
(the inverse transpose, renormalised when M is not a rotation). A mirroring matrix (det < 0)
swaps two corners so the winding (geometric normal) stays on the side of the shading normals.
"""
from __future__ import annotations

import numpy as np

GEOMETRY_TYPES = ("MESH", "CURVE", "SURFACE", "FONT", "META")


class LocalMesh:
    """One mesh in object space: positions, normals (T, 3, 3) float32, mat_index (T,) int32."""
    __slots__ = ("positions", "normals", "mat_index")

    def __init__(self, positions, normals, mat_index):
        self.positions, self.normals, self.mat_index = positions, normals, mat_index

    @property
    def triangle_count(self) -> int:
        return len(self.mat_index)


def _attribute(mesh, name, domain, dtype, width, count):
    """A built-in attribute as a flat numpy array via foreach_get, or None if absent."""
    attr = mesh.attributes.get(name)
    if attr is None or attr.domain != domain:
        return None
    out = np.empty(count * width, dtype)
    attr.data.foreach_get("vector" if width == 3 else "value", out)
    return out


class BadMesh(ValueError):
    """A mesh whose topology refers past the end of its own arrays; the message says where."""


def _ints(mesh, attr_name, domain, width, count, collection, prop):
    """A built-in int attribute (count·width,) int32, or the RNA property when it is absent."""
    out = _attribute(mesh, attr_name, domain, np.int32, width, count)
    if out is None:
        out = np.empty(count * width, np.int32)
        collection.foreach_get(prop, out)
    return out


def _out_of_range(values, n: int, what: str, target: str, per: int = 1):
    """A message for the first entry of `values` outside [0, n) (`per` entries per item), or None."""
    bad = np.flatnonzero((values < 0) | (values >= n))
    if len(bad):
        return f"{what} {bad[0] // per} refers to {target} {values[bad[0]]}, but it has {n}"
    return None


def check_topology(mesh):
    """Range-check what Blender's triangulation and normals read; returns corner_v (L,) int32.

    Face offsets: face f has corners [start_f, start_f + total_f) with start_0 = 0, at least 3
    corners, each face beginning where the one before ends and the last ending at L. Corner
    vertices in [0, V), corner edges in [0, E), edge vertices in [0, V). Raises BadMesh. Reads
    only flat arrays with foreach_get: nothing Blender computes lazily.
    """
    V, E, L, P = len(mesh.vertices), len(mesh.edges), len(mesh.loops), len(mesh.polygons)
    if P:
        start = np.empty(P, np.int32)
        total = np.empty(P, np.int32)
        mesh.polygons.foreach_get("loop_start", start)
        mesh.polygons.foreach_get("loop_total", total)
        start, total = start.astype(np.int64), total.astype(np.int64)    # no int32 overflow in the sum
        end = start + total
        prev_end = np.concatenate([[0], end[:-1]])
        bad = np.flatnonzero((start != prev_end) | (total < 3) | (end > L))
        if len(bad) or end[-1] != L:
            f = int(bad[0]) if len(bad) else P - 1
            if total[f] < 3:
                raise BadMesh(f"face {f} has {total[f]} corners (a face needs at least 3)")
            raise BadMesh(f"face {f} has corners {start[f]} to {end[f] - 1}, but it has {L} corners")
    corner_v = _ints(mesh, ".corner_vert", "CORNER", 1, L, mesh.loops, "vertex_index")
    problem = _out_of_range(corner_v, V, "corner", "vertex")
    if problem is None and L:
        corner_e = _ints(mesh, ".corner_edge", "CORNER", 1, L, mesh.loops, "edge_index")
        problem = _out_of_range(corner_e, E, "corner", "edge")
    if problem is None and E:
        edge_v = _ints(mesh, ".edge_verts", "EDGE", 2, E, mesh.edges, "vertices")
        problem = _out_of_range(edge_v, V, "edge", "vertex", per=2)
    if problem is not None:
        raise BadMesh(problem)
    return corner_v


def read_mesh(mesh) -> LocalMesh:
    """The triangles of a bpy Mesh (already evaluated: modifiers applied) in object space.

    Raises BadMesh (check_topology) before touching loop_triangles when the topology is damaged.
    """
    corner_v = check_topology(mesh)
    tris = mesh.loop_triangles
    T, L, V = len(tris), len(mesh.loops), len(mesh.vertices)
    if T == 0:
        z = np.zeros((0, 3, 3), np.float32)
        return LocalMesh(z, z.copy(), np.zeros(0, np.int32))
    tri_loops = np.empty(T * 3, np.int32)
    tris.foreach_get("loops", tri_loops)
    if len(tri_loops) and (tri_loops.min() < 0 or tri_loops.max() >= L):  # cheap, and guards the take() below
        raise BadMesh(f"its triangulation refers to corner {tri_loops.max()} of {L}")
    co = _attribute(mesh, "position", "POINT", np.float32, 3, V)
    if co is None:
        co = np.empty(V * 3, np.float32)
        mesh.vertices.foreach_get("co", co)
    cn = np.empty(L * 3, np.float32)
    mesh.corner_normals.foreach_get("vector", cn)
    face_mat = _attribute(mesh, "material_index", "FACE", np.int32, 1, len(mesh.polygons))
    if face_mat is None:  # absent: every face uses slot 0
        mat_index = np.zeros(T, np.int32)
    else:
        tri_face = np.empty(T, np.int32)
        mesh.loop_triangle_polygons.foreach_get("value", tri_face)
        mat_index = np.take(face_mat, tri_face)  # material slots out of range: clamped by the exporter
    positions = np.take(co.reshape(V, 3), np.take(corner_v, tri_loops), axis=0).reshape(T, 3, 3)  # (T, 3, 3)
    normals = np.take(cn.reshape(L, 3), tri_loops, axis=0).reshape(T, 3, 3)  # (T, 3, 3) float32
    return LocalMesh(positions, normals, mat_index)


def place(local: LocalMesh, matrix, out_positions: np.ndarray, out_normals: np.ndarray) -> None:
    """Write `local` transformed by `matrix` ((4, 4)) into out_positions/out_normals ((T, 3, 3))."""
    if local.triangle_count == 0:
        return
    m = np.asarray(matrix, np.float64)
    m3 = m[:3, :3]
    p_in, n_in = local.positions.reshape(-1, 3), local.normals.reshape(-1, 3)
    p_out, n_out = out_positions.reshape(-1, 3), out_normals.reshape(-1, 3)
    np.matmul(p_in, m3.T.astype(np.float32), out=p_out)  # p' = p M₃ᵀ + t
    p_out += m[:3, 3].astype(np.float32)
    try:
        inv = np.linalg.inv(m3)
    except np.linalg.LinAlgError:  # a zero scale: positions collapse, normals are meaningless
        inv = np.eye(3)
    np.matmul(n_in, inv.astype(np.float32), out=n_out)  # n' = n M₃⁻¹ (row vectors: (M₃⁻¹)ᵀ n)
    if not np.allclose(m3.T @ m3, np.eye(3), atol=1e-6):  # not a rotation: renormalise
        length = np.sqrt(np.einsum("ij,ij->i", n_out, n_out))
        np.divide(n_out, np.maximum(length, 1e-30)[:, None], out=n_out)
    if np.linalg.det(m3) < 0:  # mirrored: swap corners 1 and 2 to keep the winding
        out_positions[:, [1, 2]] = out_positions[:, [2, 1]]
        out_normals[:, [1, 2]] = out_normals[:, [2, 1]]
