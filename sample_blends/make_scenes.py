"""Build the paper's sample scenes in bpy and save them as .blend files next to this script.

    .venv/bin/python sample_blends/make_scenes.py            # all scenes
    .venv/bin/python sample_blends/make_scenes.py fig10      # some
    .venv/bin/python sample_blends/make_scenes.py --out DIR  # somewhere else (tests)

Doi, Morimoto, Tsuruno 2021, "Global Illumination-Aware Stylised Shading". Placements are
approximate (the paper gives no scene files); each scene models what its figure needs:

    fig02  Fig. 2/3 (§4.2): a diffuse remapping sphere on a floor with a diffuse + glossy
           component (Principled, roughness 0.3), two area lights, a hue-sweep ramp blue → red.
    fig04  Fig. 4 (§4.3): a cylinder, two cubes and a bumpy sphere (Displace modifier), all
           remapping objects with a pure white ramp, on a floor, one area light, 960×540.
    fig10  Fig. 10 (§5.4.1, caustics): a glass sphere between a sphere light (point light with a
           radius, soft falloff off) and a diffuse remapping sphere on a floor.
    fig11  Fig. 11 (§5.4.2, refraction): a remapping sphere seen partly through a glass slab.
    fig12  Fig. 12 (§5.4.3): two glossy remapping spheres (red and green ramps) in a Cornell-like
           box with coloured walls, an area light in the ceiling: mutual reflections.
    fig13  Fig. 13 (§5.4.4): a stylised scene, 512×256: a water surface (a glass plane with a
           gentle wave displacement) reflecting a remapping sphere, and a pillar casting a soft
           shadow onto it (a red/yellow two-colour ramp: "red shadows", "yellow reflections").
    lights64  not a figure: 64 sphere lights in a hall, the many-lights benchmark (bench_cycles).
    principled  not a figure: five spheres and a floor with Blender's default Principled BSDF
           (Multiscatter GGX; only Base Color, Roughness and Metallic set), a grey world and a
           sun with Blender's default angle: the default-material benchmark (bench_cycles).

Every scene: render engine "CYCLES" (our engine may not be registered when the file is opened),
512×512 unless stated, every Glossy/Glass node and the Principled BSDF with plain GGX (not
multiscatter, so Cycles matches a single-scatter tracer; but `principled`), a black world unless stated, and the
camera placed so that it does not see the emitting side of an area light (checked below).
Remapping objects get obj.gistyle.remap = True and a ramp via properties.set_ramp; the GI
Stylise settings (scene.gistyle) follow the paper's Table 1 for the FTV figures (rays per
pixel, photons per pass, iterations, α = 0.6; the initial radius stays relative, since the
paper's radius 1 is in its own scene units); the ACP figures store 64 spp (the paper's Fig. 4
used 1000). y_min / y_max were chosen from Cycles renders of each scene so that the ramp's
colours split the remapping object's luminance range (two-colour ramps switch at
Y = (y_min + y_max) / 2).
"""
from __future__ import annotations

import math
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
if REPO not in sys.path:
    sys.path.insert(0, REPO)

import bpy  # noqa: E402
from bpy_extras.object_utils import world_to_camera_view  # noqa: E402
from mathutils import Vector  # noqa: E402

from gistyle_addon import properties  # noqa: E402

# ---- ramps (the 1D textures t) ------------------------------------------------------------------
HUE_SWEEP = [(0.0, (0.0, 0.0, 1.0)), (0.25, (0.0, 1.0, 1.0)), (0.5, (0.0, 1.0, 0.0)),
             (0.75, (1.0, 1.0, 0.0)), (1.0, (1.0, 0.0, 0.0))]  # blue -> red through green
WHITE = [(0.0, (1.0, 1.0, 1.0))]


def two_colour(dark, light, threshold=0.5):
    """A quantised (CONSTANT) two-colour ramp: `dark` below u = threshold, `light` above."""
    return [(0.0, dark), (threshold, light)]


# ---- building blocks ----------------------------------------------------------------------------
def new_scene(width=512, height=512):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.preferences.filepaths.save_version = 0  # no .blend1 backups
    properties.register()
    scene = bpy.context.scene
    r = scene.render
    r.engine = "CYCLES"
    r.resolution_x, r.resolution_y, r.resolution_percentage = width, height, 100
    c = scene.cycles
    c.samples = 128
    c.use_denoising = False
    c.pixel_filter_type = "BOX"
    c.blur_glossy = 0.0
    c.sample_clamp_direct = c.sample_clamp_indirect = 0.0
    c.caustics_reflective = c.caustics_refractive = True
    c.max_bounces, c.diffuse_bounces, c.glossy_bounces, c.transmission_bounces = 8, 4, 4, 8
    world = bpy.data.worlds.new("World")
    world.use_nodes = True
    bg = next(n for n in world.node_tree.nodes if n.type == "BACKGROUND")
    bg.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    scene.world = world
    return scene


def set_world(scene, rgb, strength=1.0):
    bg = next(n for n in scene.world.node_tree.nodes if n.type == "BACKGROUND")
    bg.inputs["Color"].default_value = (*rgb, 1.0)
    bg.inputs["Strength"].default_value = strength


def gistyle_settings(scene, **values):
    for k, v in values.items():
        setattr(scene.gistyle, k, v)


def _material(name):
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nodes = mat.node_tree.nodes
    for n in list(nodes):
        if n.type != "OUTPUT_MATERIAL":
            nodes.remove(n)
    return mat, nodes, next(n for n in nodes if n.type == "OUTPUT_MATERIAL")


def _shader_material(name, idname, **inputs):
    mat, nodes, out = _material(name)
    node = nodes.new(idname)
    if hasattr(node, "distribution"):
        node.distribution = "GGX"
    for k, v in inputs.items():
        node.inputs[k].default_value = v
    mat.node_tree.links.new(node.outputs[0], out.inputs["Surface"])
    mat.diffuse_color = (*inputs.get("Color", inputs.get("Base Color", (0.8, 0.8, 0.8, 1.0)))[:3], 1.0)
    return mat


def diffuse(name, rgb):
    return _shader_material(name, "ShaderNodeBsdfDiffuse", Color=(*rgb, 1.0), Roughness=0.0)


def principled(name, rgb, roughness, metallic=0.0):
    return _shader_material(name, "ShaderNodeBsdfPrincipled", **{
        "Base Color": (*rgb, 1.0), "Roughness": roughness, "Metallic": metallic})


def default_principled(name, rgb, roughness, metallic=0.0):
    """A Principled BSDF as Blender makes it (Multiscatter GGX, every other input at its default)."""
    mat, nodes, out = _material(name)
    node = nodes.new("ShaderNodeBsdfPrincipled")
    node.inputs["Base Color"].default_value = (*rgb, 1.0)
    node.inputs["Roughness"].default_value = roughness
    node.inputs["Metallic"].default_value = metallic
    mat.node_tree.links.new(node.outputs[0], out.inputs["Surface"])
    return mat


def glass(name, ior=1.5, roughness=0.0, rgb=(1.0, 1.0, 1.0)):
    return _shader_material(name, "ShaderNodeBsdfGlass", Color=(*rgb, 1.0), Roughness=roughness, IOR=ior)


def assign(obj, mat):
    obj.data.materials.clear()
    obj.data.materials.append(mat)
    return obj


def _active():
    obj = bpy.context.view_layer.objects.active
    bpy.ops.object.select_all(action="DESELECT")
    return obj


def uv_sphere(name, radius, location, segments=64, rings=32):
    bpy.ops.mesh.primitive_uv_sphere_add(segments=segments, ring_count=rings, radius=radius, location=location)
    obj = _active()
    obj.name = obj.data.name = name
    obj.data.shade_smooth()
    return obj


def cube(name, size, location, rotation=(0.0, 0.0, 0.0), scale=(1.0, 1.0, 1.0)):
    bpy.ops.mesh.primitive_cube_add(size=size, location=location, rotation=rotation)
    obj = _active()
    obj.name = obj.data.name = name
    obj.scale = scale
    return obj


def cylinder(name, radius, depth, location, vertices=64):
    bpy.ops.mesh.primitive_cylinder_add(vertices=vertices, radius=radius, depth=depth, location=location)
    obj = _active()
    obj.name = obj.data.name = name
    obj.data.shade_smooth()
    # Keep the caps flat: split normals at the rim (sharp edges by angle).
    obj.data.set_sharp_from_angle(angle=math.radians(30))
    return obj


def plane(name, size, location=(0.0, 0.0, 0.0), rotation=(0.0, 0.0, 0.0), cuts=0):
    if cuts:
        bpy.ops.mesh.primitive_grid_add(x_subdivisions=cuts, y_subdivisions=cuts, size=size,
                                        location=location, rotation=rotation)
    else:
        bpy.ops.mesh.primitive_plane_add(size=size, location=location, rotation=rotation)
    obj = _active()
    obj.name = obj.data.name = name
    return obj


def look_at(obj, target):
    """Rotate obj so its local -Z points at `target` (its local +Y stays up)."""
    d = Vector(target) - obj.location
    obj.rotation_euler = d.to_track_quat("-Z", "Y").to_euler()


def camera(scene, location, target, lens=50.0):
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.data.lens = lens
    cam.location = location
    look_at(cam, target)
    scene.collection.objects.link(cam)
    scene.camera = cam
    return cam


def area_light(scene, name, location, target, power, size, size_y=None, shape="SQUARE"):
    data = bpy.data.lights.new(name, "AREA")
    data.energy, data.shape, data.size = power, shape, size
    if size_y is not None:
        data.size_y = size_y
    obj = bpy.data.objects.new(name, data)
    obj.location = location
    look_at(obj, target)
    scene.collection.objects.link(obj)
    return obj


def point_light(scene, name, location, power, radius, soft_falloff=False):
    data = bpy.data.lights.new(name, "POINT")
    data.energy, data.shadow_soft_size, data.use_soft_falloff = power, radius, soft_falloff
    obj = bpy.data.objects.new(name, data)
    obj.location = location
    scene.collection.objects.link(obj)
    return obj


def remap(obj, stops, y_min, y_max, w_min=0.0, interpolation="LINEAR"):
    """Make obj a remapping object (paper §3) with ramp `stops` and the Eq. 1/2 parameters."""
    g = obj.gistyle
    g.remap, g.y_min, g.y_max, g.w_min = True, y_min, y_max, w_min
    properties.set_ramp(obj, stops, interpolation=interpolation)
    return obj


def check_lights_not_seen(scene):
    """Fail if the camera's frame contains the emitting side of an area light."""
    bpy.context.view_layer.update()
    cam = scene.camera
    for obj in scene.objects:
        if obj.type != "LIGHT" or obj.data.type != "AREA":
            continue
        m = obj.matrix_world
        facing = (m.col[2].xyz * -1.0).dot(cam.matrix_world.translation - m.translation) > 0
        hx, hy = obj.data.size / 2, (obj.data.size_y if obj.data.shape in ("RECTANGLE", "ELLIPSE")
                                     else obj.data.size) / 2
        for lx, ly in ((0, 0), (hx, hy), (-hx, hy), (hx, -hy), (-hx, -hy)):
            p = world_to_camera_view(scene, cam, m @ Vector((lx, ly, 0.0)))
            if facing and p.z > 0 and 0 <= p.x <= 1 and 0 <= p.y <= 1:
                raise RuntimeError(f"{scene.name}: the camera sees area light '{obj.name}'")


OUT_DIR = [HERE]


def save(scene, name):
    check_lights_not_seen(scene)
    path = os.path.join(OUT_DIR[0], name + ".blend")
    bpy.ops.wm.save_as_mainfile(filepath=path, compress=True, check_existing=False)
    properties.unregister()
    return path


# ---- the scenes ---------------------------------------------------------------------------------
def fig02():
    """Fig. 2/3: diffuse remapping sphere, glossy floor, two area lights, hue sweep."""
    scene = new_scene()
    assign(plane("Floor", 30.0), principled("FloorGlossy", (0.8, 0.8, 0.8), roughness=0.3))
    sphere = assign(uv_sphere("Sphere", 1.0, (0.0, 0.0, 1.0)), diffuse("SphereDiffuse", (0.8, 0.8, 0.8)))
    remap(sphere, HUE_SWEEP, y_min=0.25, y_max=0.9)  # the sphere spans Y ~ 0.34 .. 0.88
    area_light(scene, "KeyLight", (-3.0, -3.0, 4.0), (0.0, 0.0, 1.0), power=200.0, size=2.0)
    area_light(scene, "FillLight", (4.0, -1.0, 2.5), (0.0, 0.0, 1.0), power=80.0, size=1.5)
    camera(scene, (0.0, -7.5, 2.8), (0.0, 0.0, 0.75))
    gistyle_settings(scene, method="ACP", samples=64)
    return save(scene, "fig02")


def fig04():
    """Fig. 4: four remapping objects (white ramp) on a floor, one area light, 960×540."""
    scene = new_scene(960, 540)
    grey = diffuse("Grey", (0.8, 0.8, 0.8))
    assign(plane("Floor", 30.0), diffuse("FloorDiffuse", (0.7, 0.7, 0.7)))
    objs = [
        assign(cylinder("Cylinder", 0.5, 1.6, (-2.4, 0.6, 0.8)), grey),
        assign(cube("CubeA", 1.0, (-0.9, -0.4, 0.5), rotation=(0, 0, math.radians(25))), grey),
        assign(cube("CubeB", 0.7, (2.6, 0.9, 0.35), rotation=(0, 0, math.radians(-15))), grey),
    ]
    bumpy = assign(uv_sphere("BumpySphere", 0.8, (0.9, 0.3, 0.85), segments=96, rings=48), grey)
    tex = bpy.data.textures.new("Bumps", type="CLOUDS")
    tex.noise_scale, tex.noise_depth = 0.25, 1
    disp = bumpy.modifiers.new("Displace", "DISPLACE")
    disp.texture, disp.strength, disp.mid_level = tex, 0.12, 0.5
    objs.append(bumpy)
    for obj in objs:
        remap(obj, WHITE, y_min=0.0, y_max=1.0)
    area_light(scene, "Light", (-2.0, -3.0, 5.0), (0.0, 0.0, 0.5), power=350.0, size=3.0)
    camera(scene, (0.0, -7.0, 3.2), (0.0, 0.2, 0.6), lens=40.0)
    gistyle_settings(scene, method="ACP", samples=64)
    return save(scene, "fig04")


def fig10():
    """Fig. 10: caustics from a glass sphere onto a diffuse remapping sphere."""
    scene = new_scene()
    assign(plane("Floor", 30.0), diffuse("FloorDiffuse", (0.7, 0.7, 0.7)))
    sphere = assign(uv_sphere("RemapSphere", 0.8, (0.0, 0.0, 0.8)), diffuse("SphereDiffuse", (0.8, 0.8, 0.8)))
    # The glass ball sits on the line from the light to the sphere's upper left: its caustic
    # (a ball lens, focal length n R / (2 (n - 1)) ~ 0.7 from its centre) lands on the sphere,
    # inside the ball's shadow; the rest of the sphere is lit directly.
    assign(uv_sphere("GlassSphere", 0.45, (-0.89, -0.49, 2.35)), glass("Glass", ior=1.5))
    point_light(scene, "SphereLight", (-2.2, -1.2, 4.4), power=600.0, radius=0.1, soft_falloff=False)
    remap(sphere, two_colour((0.08, 0.12, 0.45), (1.0, 0.85, 0.25)), y_min=0.0, y_max=0.4,
          interpolation="CONSTANT")
    camera(scene, (0.0, -6.5, 2.0), (0.0, 0.0, 1.35))
    gistyle_settings(scene, method="FTV", ftv_rays_per_pixel=4, ftv_photons=20000, ftv_iterations=100,
                     ftv_alpha=0.6)
    return save(scene, "fig10")


def fig11():
    """Fig. 11: a remapping sphere seen partly through a glass slab."""
    scene = new_scene()
    assign(plane("Floor", 30.0), diffuse("FloorDiffuse", (0.7, 0.7, 0.7)))
    sphere = assign(uv_sphere("RemapSphere", 0.7, (0.0, 0.8, 0.7)), diffuse("SphereDiffuse", (0.8, 0.8, 0.8)))
    # The slab stands 1 mm above the floor: a bottom face coplanar with the floor is a float tie that
    # Cycles and GI Stylise resolve differently (tests/test_cycles_match.py, docs/methods.md "PT").
    assign(cube("GlassSlab", 1.0, (0.5, -0.7, 0.801), rotation=(0, 0, math.radians(35)), scale=(1.0, 0.45, 1.6)),
           glass("Glass", ior=1.5))
    area_light(scene, "Light", (-2.5, -2.5, 4.0), (0.0, 0.5, 0.5), power=300.0, size=2.0)
    remap(sphere, two_colour((0.45, 0.05, 0.1), (1.0, 0.75, 0.35)), y_min=0.0, y_max=1.4,
          interpolation="CONSTANT")
    camera(scene, (0.0, -5.5, 1.5), (0.0, 0.4, 0.7))
    gistyle_settings(scene, method="FTV", ftv_rays_per_pixel=16, ftv_photons=20000, ftv_iterations=100,
                     ftv_alpha=0.6)
    return save(scene, "fig11")


def fig12():
    """Fig. 12: two glossy remapping spheres in a Cornell-like box, area light in the ceiling."""
    scene = new_scene()
    white = diffuse("White", (0.73, 0.73, 0.73))
    floor = assign(plane("Floor", 2.0, (0.0, -1.0, 0.0)), white)  # reaches out of the box's open
    floor.scale = (1.0, 2.0, 1.0)  # front, so the camera sees no void below it
    assign(plane("Ceiling", 2.0, (0.0, 0.0, 2.0), rotation=(math.pi, 0, 0)), white)
    assign(plane("BackWall", 2.0, (0.0, 1.0, 1.0), rotation=(math.pi / 2, 0, 0)), white)
    assign(plane("LeftWall", 2.0, (-1.0, 0.0, 1.0), rotation=(0, math.pi / 2, 0)), diffuse("Red", (0.63, 0.065, 0.05)))
    assign(plane("RightWall", 2.0, (1.0, 0.0, 1.0), rotation=(0, -math.pi / 2, 0)), diffuse("Green", (0.14, 0.45, 0.09)))
    glossy = principled("GlossySphere", (0.8, 0.8, 0.8), roughness=0.15)
    a = assign(uv_sphere("SphereRed", 0.4, (-0.45, 0.25, 0.4)), glossy)
    b = assign(uv_sphere("SphereGreen", 0.4, (0.45, -0.2, 0.4)), glossy)
    remap(a, two_colour((0.35, 0.02, 0.02), (1.0, 0.3, 0.25)), y_min=0.0, y_max=0.6, interpolation="CONSTANT")
    remap(b, two_colour((0.02, 0.25, 0.05), (0.4, 1.0, 0.35)), y_min=0.0, y_max=0.6, interpolation="CONSTANT")
    area_light(scene, "CeilingLight", (0.0, 0.0, 1.98), (0.0, 0.0, 0.0), power=30.0, size=0.5)
    camera(scene, (0.0, -3.6, 1.0), (0.0, 0.0, 0.6), lens=50.0)
    gistyle_settings(scene, method="FTV", ftv_rays_per_pixel=16, ftv_photons=1000, ftv_iterations=200,
                     ftv_alpha=0.6)
    return save(scene, "fig12")


def fig13():
    """Fig. 13: stylised water scene: wavy glass water, remapping sphere, soft shadow of a pillar.

    The water is one glass surface over deep water (no seabed: the refracted part is dark, so
    the surface shows mainly reflections of the sky and of the remapping sphere, the paper's
    "yellow reflections"). The pillar stands between the area light and the sphere and casts
    a soft shadow on it ("red shadows").
    """
    scene = new_scene(512, 256)
    set_world(scene, (0.25, 0.35, 0.55), strength=0.3)
    water = assign(plane("Water", 16.0, (0.0, 1.0, 0.0), cuts=96), glass("Water", ior=1.33))
    waves = bpy.data.textures.new("Waves", type="WOOD")
    waves.wood_type, waves.noise_basis_2, waves.noise_scale = "BANDNOISE", "SIN", 0.6
    waves.turbulence = 2.0
    disp = water.modifiers.new("Waves", "DISPLACE")
    disp.texture, disp.strength, disp.mid_level, disp.direction = waves, 0.05, 0.5, "Z"
    water.data.shade_smooth()
    sphere = assign(uv_sphere("RemapSphere", 1.0, (0.3, 2.0, 1.05)), diffuse("SphereDiffuse", (0.8, 0.8, 0.8)))
    assign(cylinder("Pillar", 0.3, 4.0, (-1.0, 1.25, 1.5)), diffuse("Stone", (0.5, 0.5, 0.5)))
    area_light(scene, "Sun", (-5.0, -1.0, 5.0), (0.3, 2.0, 1.05), power=1200.0, size=2.0)
    remap(sphere, two_colour((0.75, 0.08, 0.06), (1.0, 0.85, 0.2)), y_min=0.0, y_max=0.7,
          interpolation="CONSTANT")
    camera(scene, (1.2, -5.0, 1.1), (-0.1, 1.8, 0.7), lens=32.0)
    gistyle_settings(scene, method="FTV", ftv_rays_per_pixel=16, ftv_photons=10000, ftv_iterations=1000,
                     ftv_alpha=0.6)
    return save(scene, "fig13")


def lights64():
    """Many lights (issue 15's light-selection benchmark, not a paper figure): a 40 m hall lit by
    64 small sphere lights in a 16 × 4 grid 1.2 m above the floor, of powers 3–30 W and two
    colours, with 8 pillars; the camera looks down the hall, so every shading point has a few
    near lights and dozens of far ones. Selecting lights in proportion to power spends most
    samples on lights too far to matter; a light tree does not."""
    scene = new_scene(512, 256)
    assign(plane("Floor", 40.0), diffuse("Floor", (0.7, 0.7, 0.7)))
    assign(plane("BackWall", 40.0, (0.0, 6.0, 5.0), rotation=(math.pi / 2, 0, 0)), diffuse("Wall", (0.6, 0.55, 0.5)))
    pillar = diffuse("Pillar", (0.5, 0.6, 0.7))
    for k in range(8):
        assign(cube(f"Pillar{k}", 1.0, (-17.5 + 5.0 * k, 1.8 if k % 2 else -1.8, 1.25), scale=(0.3, 0.3, 1.25)), pillar)
    for k in range(64):
        col, row = k % 16, k // 16
        light = point_light(scene, f"Light{k:02d}", (-18.0 + 2.4 * col, -3.75 + 2.5 * row, 1.2),
                            power=3.0 + 27.0 * ((37 * k) % 64) / 63.0, radius=0.05, soft_falloff=False)
        light.data.color = (1.0, 0.8, 0.6) if (col + row) % 2 else (0.6, 0.8, 1.0)
    camera(scene, (-21.0, -1.0, 2.6), (-6.0, 0.5, 0.4), lens=28.0)
    gistyle_settings(scene, method="PT")
    return save(scene, "lights64")


def principled_scene():
    """Blender's default materials (issue 14's benchmark, not a paper figure): a floor and five
    spheres with default Principled BSDFs (dielectric at roughness 0.05, 0.5 and 1, a gold metal at
    0.5 and a white metal at 1), a grey world (0.4) and a sun of strength 3 at Blender's default
    angle, so both the world's multiple bounces and a sharp key light show."""
    scene = new_scene(512, 256)
    set_world(scene, (0.4, 0.4, 0.4))
    assign(plane("Floor", 30.0), default_principled("Floor", (0.5, 0.5, 0.5), 0.5))
    spheres = [((0.8, 0.1, 0.1), 0.05, 0.0), ((0.1, 0.3, 0.8), 0.5, 0.0), ((0.9, 0.9, 0.9), 1.0, 0.0),
               ((1.0, 0.766, 0.336), 0.5, 1.0), ((1.0, 1.0, 1.0), 1.0, 1.0)]
    for k, (rgb, rough, metal) in enumerate(spheres):
        assign(uv_sphere(f"Sphere{k}", 0.5, (-2.2 + 1.1 * k, 0.0, 0.5)),
               default_principled(f"Principled{k}", rgb, rough, metal))
    data = bpy.data.lights.new("Sun", "SUN")
    data.energy = 3.0
    sun = bpy.data.objects.new("Sun", data)
    sun.rotation_euler = (math.radians(40.0), math.radians(20.0), math.radians(30.0))
    scene.collection.objects.link(sun)
    camera(scene, (0.0, -6.5, 2.4), (0.0, 0.0, 0.4), lens=35.0)
    gistyle_settings(scene, method="PT")
    return save(scene, "principled")


SCENES = {"fig02": fig02, "fig04": fig04, "fig10": fig10, "fig11": fig11, "fig12": fig12, "fig13": fig13,
          "lights64": lights64, "principled": principled_scene}


def main(names=None, out_dir=None):
    OUT_DIR[0] = out_dir or HERE
    os.makedirs(OUT_DIR[0], exist_ok=True)
    paths = []
    for name in names or SCENES:
        paths.append(SCENES[name]())
        print(f"wrote {paths[-1]} ({os.path.getsize(paths[-1]) / 1024:.0f} KiB)")
    return paths


if __name__ == "__main__":
    code = 0
    try:
        args = sys.argv[1:]
        out = None
        if "--out" in args:
            k = args.index("--out")
            out, args = args[k + 1], args[:k] + args[k + 2:]
        unknown = [a for a in args if a not in SCENES]
        if unknown:
            raise SystemExit(f"unknown scene(s) {unknown}; choose from {', '.join(SCENES)}")
        main(args, out)
    except BaseException:  # report, and never leave a class registered (bpy would hang at exit)
        import traceback
        traceback.print_exc()
        code = 1
    finally:
        properties.unregister()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
