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


def read_mesh(mesh) -> LocalMesh:
    """The triangles of a bpy Mesh (already evaluated: modifiers applied) in object space."""
    tris = mesh.loop_triangles
    T, L, V = len(tris), len(mesh.loops), len(mesh.vertices)
    if T == 0:
        z = np.zeros((0, 3, 3), np.float32)
        return LocalMesh(z, z.copy(), np.zeros(0, np.int32))
    tri_loops = np.empty(T * 3, np.int32)
    tris.foreach_get("loops", tri_loops)
    # Built-in attributes are read directly (10-100x faster than the per-item RNA properties).
    corner_v = _attribute(mesh, ".corner_vert", "CORNER", np.int32, 1, L)
    if corner_v is None:
        corner_v = np.empty(L, np.int32)
        mesh.loops.foreach_get("vertex_index", corner_v)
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
        mat_index = np.take(face_mat, tri_face)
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
