"""Per-corner attributes the shader programs read: UV maps, colour attributes, MikkTSpace
tangents, Generated and Object coordinates (native/shading/hit.py's ShadingData.corner).

    cols = read_corners(obj, mesh, attrs, warnings)   # {key: (T, 3, w) float32}, object space
    corner, layout = assemble(items, attrs, T)        # (T, 3, C) float32, (L_N,) int64

Keys: ("uv", j) w = 2, ("color", j) w = 4 (linear RGBA; point-domain attributes are read per
corner through the corner's vertex), ("tangent", j) w = 4 (Blender's MikkTSpace tangent of UV
set j, `Mesh.calc_tangents`, and the bitangent sign), ("gen",) w = 3 (the mesh's texture space
mapped to [0, 1]³, as Blender's Generated coordinates), ("obj",) w = 3 (object space). An
attribute a mesh lacks reads 0 (as in Cycles), with a message naming the object.
"""
from __future__ import annotations

import numpy as np

from native.shading import hit as H


def _tri_loops(mesh) -> np.ndarray:
    tris = mesh.loop_triangles
    out = np.empty(len(tris) * 3, np.int32)
    tris.foreach_get("loops", out)
    return out


def _uv_layer(mesh, name: str):
    if name == "":
        layers = mesh.uv_layers
        return next((u for u in layers if u.active_render), layers.active if len(layers) else None)
    return mesh.uv_layers.get(name)


def _color_attribute(mesh, name: str):
    ca = getattr(mesh, "color_attributes", None)
    if ca is None:
        return None
    if name == "":
        idx = getattr(ca, "render_color_index", -1)
        if 0 <= idx < len(ca):
            return ca[idx]
        name = getattr(ca, "default_color_name", "") or ""
        if not name:
            return ca[0] if len(ca) else None
    return ca.get(name)


def read_corners(obj, mesh, attrs, warnings: list, uses=None) -> dict:
    """The attributes `attrs` (shader_graph.Attributes) names, for the triangles of an evaluated
    mesh (the order of mesh.loop_triangles, as mesh.read_mesh). uses: (UV map names, colour
    attribute names) the object's materials read (None: all); only those are read, and only
    their absence is reported."""
    out = {}
    tl = _tri_loops(mesh)
    T, L = len(tl) // 3, len(mesh.loops)
    if T == 0:
        return out
    missing = []
    for j, name in enumerate(attrs.uv):
        if uses is not None and name not in uses[0]:
            continue
        layer = _uv_layer(mesh, name)
        if layer is None:
            missing.append(f"UV map '{name}'" if name else "a UV map")
            continue
        uv = np.empty(L * 2, np.float32)
        layer.uv.foreach_get("vector", uv)
        out[("uv", j)] = uv.reshape(L, 2)[tl].reshape(T, 3, 2)
    corner_v = None
    for j, name in enumerate(attrs.color):
        if uses is not None and name not in uses[1]:
            continue
        att = _color_attribute(mesh, name)
        if att is None or att.data_type not in ("FLOAT_COLOR", "BYTE_COLOR"):
            missing.append(f"colour attribute '{name}'" if name else "a colour attribute")
            continue
        n = len(att.data)
        col = np.empty(n * 4, np.float32)
        att.data.foreach_get("color", col)
        col = col.reshape(n, 4)
        if att.domain == "POINT":
            if corner_v is None:
                corner_v = np.empty(L, np.int32)
                mesh.loops.foreach_get("vertex_index", corner_v)
            col = col[corner_v]
        elif att.domain != "CORNER":
            missing.append(f"colour attribute '{name}' on the {att.domain.lower()} domain")
            continue
        out[("color", j)] = col[tl].reshape(T, 3, 4)
    for j in sorted(attrs.tangents):
        if uses is not None and attrs.uv[j] not in uses[0]:
            continue
        layer = _uv_layer(mesh, attrs.uv[j])
        if layer is None:
            continue
        try:
            mesh.calc_tangents(uvmap=layer.name)
        except RuntimeError as e:
            warnings.append(f"object '{obj.name}': no tangents for UV map '{layer.name}' ({e}): its normal "
                            "maps render flat")
            continue
        tan = np.empty(L * 3, np.float32)
        sign = np.empty(L, np.float32)
        mesh.loops.foreach_get("tangent", tan)
        mesh.loops.foreach_get("bitangent_sign", sign)
        mesh.free_tangents()
        out[("tangent", j)] = np.concatenate([tan.reshape(L, 3), sign[:, None]], axis=1)[tl].reshape(T, 3, 4)
    if attrs.needs_generated or attrs.needs_object or getattr(attrs, "needs_position", False):
        V = len(mesh.vertices)
        co = np.empty(V * 3, np.float32)
        mesh.vertices.foreach_get("co", co)
        if corner_v is None:
            corner_v = np.empty(L, np.int32)
            mesh.loops.foreach_get("vertex_index", corner_v)
        pc = co.reshape(V, 3)[corner_v][tl].reshape(T, 3, 3)
        if attrs.needs_object:
            out[("obj",)] = pc
        if getattr(attrs, "needs_position", False):
            out[("pos",)] = pc                                  # to world space per instance
        if attrs.needs_generated:
            loc = np.array(getattr(mesh, "texspace_location", (0, 0, 0)), np.float32)
            size = np.array(getattr(mesh, "texspace_size", (1, 1, 1)), np.float32)
            size = np.where(np.abs(size) > 1e-12, size, 1.0)
            out[("gen",)] = (pc - (loc - size)) / (2.0 * size)
    if getattr(attrs, "needs_object_normal", False):
        out[("objn",)] = np.zeros((T, 3, 9), np.float32)        # filled per instance (place_corners)
    if missing:
        warnings.append(f"object '{obj.name}': its mesh has no {', no '.join(dict.fromkeys(missing))}: "
                        "these read as 0 in its materials")
    return out


def place_corners(cols: dict, matrix) -> dict:
    """cols for an instance placed with matrix (4, 4): tangents to world space by the normal
    matrix (t' = M₃⁻ᵀ t normalised, as Cycles' svm_node_tangent and normal map turn them with
    object_normal_transform; M₃ t differs where the object is scaled non-uniformly), the
    bitangent sign flipped when M mirrors (det M₃ < 0), and corners 1 and 2 swapped when it
    mirrors (as mesh.place swaps them to keep the winding)."""
    m3 = np.asarray(matrix, np.float64)[:3, :3]
    flip = np.linalg.det(m3) < 0
    try:
        mn = np.linalg.inv(m3).T
    except np.linalg.LinAlgError:
        mn = np.zeros((3, 3))
    out = {k: (a[:, [0, 2, 1]] if flip else a) for k, a in cols.items()}
    for key, a in list(out.items()):
        if key[0] == "pos":
            m4 = np.asarray(matrix, np.float64)
            out[key] = (a.astype(np.float64) @ m4[:3, :3].T + m4[:3, 3]).astype(np.float32)
            continue
        if key[0] == "objn":
            # the normal matrix M₃⁻ᵀ of this instance (object-space normal maps)
            out[key] = np.broadcast_to(mn.reshape(1, 1, 9), a.shape).astype(np.float32)
            continue
        if key[0] != "tangent":
            continue
        t = a[..., :3].astype(np.float64) @ mn.T
        ln = np.linalg.norm(t, axis=-1, keepdims=True)
        t = np.where(ln > 0, t / np.maximum(ln, 1e-30), 0.0)
        s = -a[..., 3:] if flip else a[..., 3:]
        out[key] = np.concatenate([t, s], axis=-1).astype(np.float32)
    return out


def assemble(items: list, attrs, T: int):
    """((T, 3, C) float32, (L_N,) int64) from per-item ({key: (t, 3, w)}, t) in triangle order."""
    keys = [("uv", j) for j in range(len(attrs.uv))] + [("color", j) for j in range(len(attrs.color))] + \
        [("tangent", j) for j in sorted(attrs.tangents)] + ([("gen",)] if attrs.needs_generated else []) + \
        ([("obj",)] if attrs.needs_object else []) + \
        ([("objn",)] if getattr(attrs, "needs_object_normal", False) else []) + \
        ([("pos",)] if getattr(attrs, "needs_position", False) else [])
    width = {"uv": 2, "color": 4, "tangent": 4, "gen": 3, "obj": 3, "objn": 9, "pos": 3}
    layout = np.full(H.L_N, -1, np.int64)
    col = 0
    offsets = {}
    for key in keys:
        offsets[key] = col
        base = {"uv": H.L_UV, "color": H.L_COLOR, "tangent": H.L_TANGENT, "gen": H.L_GEN, "obj": H.L_OBJ,
                "objn": H.L_OBJN, "pos": H.L_POS}[key[0]]
        layout[base + (key[1] if len(key) > 1 else 0)] = col
        col += width[key[0]]
    corner = np.zeros((T, 3, col), np.float32)                 # (T, 3, C) float32
    start = 0
    for cols, t in items:
        for key, a in cols.items():
            if key in offsets:
                corner[start:start + t, :, offsets[key]:offsets[key] + width[key[0]]] = a
        start += t
    return corner, layout
