"""G-buffer pass (raster): draws every mesh once and stores its surface for the screen-space passes.

Targets written (names exported below):

================  ==============  ===============================================================
target            format          contents
================  ==============  ===============================================================
RT0               RGBA8 UNORM     albedo.rgb (linear, not sRGB-encoded), perceptual roughness
RT1               RGBA16F         world-space unit shading normal xyz, metallic
RT2 (emissive)    RGBA16F         emissive radiance rgb (linear), material ambient occlusion
RT3 (specular)    RGBA8 UNORM     dielectric reflectance at normal incidence f0.rgb, clearcoat weight
RT4 (coat)        R8 UNORM        clearcoat perceptual roughness
RT5 (motion)      RG16F           screen-space motion: uv in the previous frame minus uv in this one
depth             DEPTH32F        window depth 0..1 (1: nothing drawn; OpenGL's default depth range)
================  ==============  ===============================================================

Motion vectors (:data:`MOTION`, the temporal passes' input): GL uv (x right, y up, 0..1 over the
frame), unjittered, of the surface point a pixel sees, from this frame's clip position to the
previous frame's: the camera's motion (``FrameData.previous_view_projection``), the object's
(``Draw.previous_world``; instance matrices and skinned poses as the previous frame drew them, kept by
engine/render/meshes.py), both. Sky pixels get the camera's rotation alone (the sky is infinitely
far: shaders/gbuffer/sky_motion.comp). On a cut (``FrameData.history`` false) every motion is 0.
Read the previous uv of pixel ``p`` as ``(p + 0.5) / size + motion``.

Jitter: every draw is moved by ``FrameData.jitter`` (a clip-space translation, ``u_jitter``), so
the depth, the surfaces and the motion vectors of TAA's sub-pixel samples agree; the motion vectors
themselves are computed from the unjittered matrices.

RT3's f0 is what a non-metal reflects head-on: ((ior - 1) / (ior + 1))^2 grey in the metallic
workflow (0.04 at UsdPreviewSurface's default ior 1.5), ``specularColor`` in the specular workflow
(where metallic is 0); lighting takes ``mix(f0, albedo, metallic)`` (UsdPreviewSurface 2.5).

RT1 stores the normal uncompressed (half floats, about 1e-3 precision per component) rather than
octahedral-packed: 8 bytes a pixel buys exact readback and no decode cost, and memory is not what
limits us at the resolutions we render. Cleared to 0 (sky: albedo 0, normal 0) and depth 1.

Materials: each UsdPreviewSurface input reads its constant, or the texture that replaces it
(``Material.textures``; UsdUVTexture's channel, scale/bias, wrap modes and UsdTransform2d), through
the shared :class:`~engine.render.textures.TextureCache`. Which inputs have textures, with which
channels and wrap modes, is compiled into the program (one variant per material layout, compiled
the first time it is drawn): branching on uniforms instead cost llvmpipe 45 ms against 19 ms for
the untextured sphere-on-a-plane golden scene at 1280x720. A texture key missing from World.textures
uses the TextureRef's fallback (one warning per key). ``normal`` is a tangent-space normal map: the
frame is the mesh's tangents when it has them, else derived per pixel (gbuffer.frag). A material
with ``opacity_threshold`` is alpha-tested (its fragments with opacity below the threshold are
discarded); one with opacity below 1 and no threshold, or with transmission, is not drawn here but
by the transparent pass (engine/render/transparent.py, :func:`is_transparent`). The camera's
MaterialOverride, when present, scales and offsets roughness and metallic of every material.

Culling: back faces are culled (MeshData triangles are counter-clockwise); a draw whose world matrix
mirrors (negative determinant) flips the front-face winding so it is culled correctly too;
double-sided draws are not culled and their back faces get the flipped normal. Meshes with groups
(GeomSubsets) are drawn one index range per group with the group's material; PointInstances
batches in one instanced draw per group (two when some instances mirror).

Skinned meshes (a Draw with a Skin, UsdSkel) are drawn by the SKINNED variant of the same program
(:func:`bind_skin`; shaders/common/skinning.glsl): positions, normals and tangents are posed by
their joints on the GPU, linear blend or dual quaternions per skin. Other meshes' programs do not
get the define at all, so they compile exactly as before.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import moderngl
import numpy as np

from engine.components.effects import MaterialOverride
from engine.components.render import Material, MeshData, TextureRef
from engine.render import textures as tex
from engine.render.frame import Draw, FrameData, jitter_matrix
from engine.render.meshes import GpuMesh, GpuSkin, MeshCache
from engine.render.passes import Pass, RenderContext, Target, View
from engine.render.shaders import DefineValue
from engine.render.uniforms import set_uniform
from engine.settings import choice_define

log = logging.getLogger(__name__)

ALBEDO_ROUGHNESS = "gbuffer.albedo_roughness"
NORMAL_METALLIC = "gbuffer.normal_metallic"
EMISSIVE = "gbuffer.emissive"
SPECULAR = "gbuffer.specular"
COAT = "gbuffer.coat"
#: RG16F screen-space motion vectors (see the module docstring): what SSR's, SSAO's and TAA's
#: temporal paths reproject with.
MOTION = "gbuffer.motion"
DEPTH = "gbuffer.depth"

VERTEX = "gbuffer/gbuffer.vert"
FRAGMENT = "gbuffer/gbuffer.frag"
VIEW_SHADER = "gbuffer/view.comp"
SKY_MOTION_SHADER = "gbuffer/sky_motion.comp"
#: Motion, in pixels, at which the ``motion`` view saturates.
MOTION_VIEW_PIXELS = 16.0

#: UsdPreviewSurface inputs a texture may replace, in the order of their texture units (MAP_*).
MAPS = ("diffuseColor", "metallic", "roughness", "normal", "occlusion", "emissiveColor", "opacity",
        "specularColor", "clearcoat", "clearcoatRoughness")
#: Inputs whose 8-bit textures are sRGB-encoded colour under TextureRef.color_space "auto".
COLOR_INPUTS = frozenset({"diffuseColor", "emissiveColor", "specularColor"})
#: TextureRef.channel values, in the order of their CHANNEL_* numbers.
CHANNELS = ("rgb", "r", "g", "b", "a")
#: Texture colour spaces (TextureRef.color_space).
COLOR_SPACES = ("auto", "raw", "sRGB")


#: How one input reads its texture: None (its constant), or (channel, wrap s, wrap t) as numbers.
MapLayout = tuple[int, int, int] | None
#: A material's layout: one MapLayout per MAPS entry. It picks the program variant.
MaterialLayout = tuple[MapLayout, ...]
NO_MAPS: MaterialLayout = (None,) * len(MAPS)


def defines(
    has_uv: bool, has_tangent: bool, instanced: bool, layout: MaterialLayout = NO_MAPS, alpha_test: bool = False,
    vertex_color: bool = False,
) -> dict[str, DefineValue]:
    """The #defines of the G-buffer program for one kind of mesh and one material layout (with
    `alpha_test`: fragments whose opacity is under u_opacity_threshold are discarded; with
    `vertex_color`: albedo and opacity times the mesh's per-vertex colours)."""
    out: dict[str, DefineValue] = {"HAS_UV": has_uv, "HAS_TANGENT": has_tangent, "INSTANCED": instanced,
                                   "ALPHA_TEST": alpha_test, "VERTEX_COLOR": vertex_color}
    out["MAPS"] = len(MAPS)
    out.update({f"WRAP_{name.upper()}": i for i, name in enumerate(tex.WRAP_MODES)})
    out.update({f"CHANNEL_{name.upper()}": i for i, name in enumerate(CHANNELS)})
    for i, (name, slot) in enumerate(zip(MAPS, layout, strict=True)):
        key = f"MAP_{name.upper()}"
        channel, wrap_s, wrap_t = slot if slot is not None else (0, 0, 0)
        out[key] = i
        out[f"{key}_PRESENT"] = slot is not None
        out[f"{key}_CHANNEL"] = channel
        out[f"{key}_WRAP_S"] = wrap_s
        out[f"{key}_WRAP_T"] = wrap_t
    return out


def bind_skin(meshes: MeshCache, draw: Draw) -> tuple[GpuSkin | None, dict[str, DefineValue]]:
    """The GPU copy of `draw`'s Skin with its joints bound (shaders/common/skinning.glsl), and the
    defines of a skinned program; (None, {}) for a draw without a skin (its programs are compiled
    exactly as before skinning existed) or whose skin does not fit its mesh (one warning)."""
    if draw.skin is None or draw.instances is not None or not draw.skin.on_gpu:
        return None, {}
    skin = meshes.skins.get(draw.skin, len(draw.mesh.positions))
    if skin is None:
        return None, {}
    skin.bind()
    return skin, {"SKINNED": True, "SKIN_DUAL_QUATERNION": bool(draw.skin.dual_quaternion)}


def jitter_uniform(frame: FrameData, size: tuple[int, int]) -> tuple[float, float]:
    """gbuffer.vert's ``u_jitter`` for `frame` at `size`: the clip-space offset per unit w of
    FrameData.jitter (the x and y translations of :func:`~engine.render.frame.jitter_matrix`)."""
    m = jitter_matrix(frame.jitter, size)
    return (float(m[0, 3]), float(m[1, 3]))


def override_vector(settings: MaterialOverride | None) -> tuple[float, float, float, float]:
    """(roughness scale, offset, metallic scale, offset) of `settings`, identity when None."""
    if settings is None:
        return (1.0, 0.0, 1.0, 0.0)
    return (
        float(settings.roughness_scale),
        float(settings.roughness_offset),
        float(settings.metallic_scale),
        float(settings.metallic_offset),
    )


def uv_transform_rows(transform: tuple[float, float, float, float, float]) -> np.ndarray:
    """(2, 3) rows of UsdTransform2d (scale u, scale v, rotation degrees, translate u, translate v):
    scale, then rotate counter-clockwise, then translate."""
    su, sv, degrees, tu, tv = (float(v) for v in transform)
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    return np.array([[c * su, -s * sv, tu], [s * su, c * sv, tv]])


def dielectric_f0(material: Material) -> tuple[float, float, float]:
    """What `material` reflects head-on where it is not metal: its specularColor in the specular
    workflow, else ((ior - 1) / (ior + 1))^2 (UsdPreviewSurface 2.5; 0.04 at ior 1.5)."""
    if material.specular_color is not None:
        return tuple(float(min(max(c, 0.0), 1.0)) for c in material.specular_color)  # type: ignore[return-value]
    ior = float(material.ior)
    f0 = ((ior - 1.0) / (ior + 1.0)) ** 2 if math.isfinite(ior) and ior > 0.0 else 0.04
    return (min(f0, 1.0),) * 3


def is_transparent(material: Material, mesh: MeshData | None = None) -> bool:
    """Whether `material` (on `mesh`) is drawn by the transparent pass rather than into the
    G-buffer: opacity below 1 (an opacity texture, or vertex opacities below 1 that the material
    reads) without an opacity threshold, or transmission."""
    if float(material.transmission) > 0.0:
        return True
    if float(material.opacity_threshold) > 0.0:
        return False
    if float(material.opacity) < 1.0 or "opacity" in material.textures:
        return True
    return bool(material.vertex_color) and mesh is not None and _translucent_vertices(mesh)


_TRANSLUCENT: dict[tuple[int, int], bool] = {}


def _translucent_vertices(mesh: MeshData) -> bool:
    """Whether some vertex colour of `mesh` has opacity below 1 (remembered per mesh version)."""
    if mesh.colors is None:
        return False
    key = (id(mesh), mesh.version)
    found = _TRANSLUCENT.get(key)
    if found is None:
        colors = np.asarray(mesh.colors)
        found = bool(colors.size) and bool((colors.reshape(-1, 4)[:, 3] < 1.0).any())
        if len(_TRANSLUCENT) > 4096:
            _TRANSLUCENT.clear()
        _TRANSLUCENT[key] = found
    return found


def decodes_srgb(name: str, ref: TextureRef, srgb_file: bool) -> bool:
    """Whether input `name` reads its texture as sRGB colour (decoded to linear)."""
    if ref.color_space not in COLOR_SPACES:
        raise ValueError(f"unknown texture color_space {ref.color_space!r}; valid: {', '.join(COLOR_SPACES)}")
    if ref.color_space == "auto":
        return name in COLOR_INPUTS and srgb_file
    return ref.color_space == "sRGB"


class GBufferPass(Pass):
    """Rasterises `frame.draws` into the G-buffer targets, uploading meshes, instance matrices and
    textures through the renderer's caches; owns the debug views of the G-buffer's contents."""

    name = "gbuffer"
    settings = MaterialOverride
    always = True  # the override is optional; the G-buffer is not
    writes = (
        Target(ALBEDO_ROUGHNESS, 4, "f1"),
        Target(NORMAL_METALLIC, 4, "f2"),
        Target(EMISSIVE, 4, "f2"),
        Target(SPECULAR, 4, "f1"),
        Target(COAT, 1, "f1"),
        Target(MOTION, 2, "f2"),
        Target(DEPTH, depth=True),
    )
    views = (
        View("albedo", raw=True, doc="the G-buffer's albedo"),
        View("normal", raw=True, doc="the world-space shading normal, n * 0.5 + 0.5"),
        View("roughness", raw=True, doc="perceptual roughness"),
        View("metallic", raw=True, doc="metallic"),
        View("depth", raw=True, doc="window depth, raw 0..1"),
        View("occlusion", raw=True, doc="the material's ambient occlusion"),
        View("f0", raw=True, doc="the dielectric reflectance at normal incidence (specularColor, or from ior)"),
        View("clearcoat", raw=True, doc="clearcoat weight in red, its roughness in green"),
        View("motion", raw=True, doc=f"the motion vectors: 0.5 + motion / {MOTION_VIEW_PIXELS:g} px in red (x) and "
             "green (y), grey where nothing moves"),
    )

    def __init__(self, gpu: RenderContext) -> None:
        super().__init__(gpu)
        self.meshes = gpu.meshes
        self.instances = gpu.instances
        self.textures = gpu.textures
        self.binder = MaterialBinder(gpu.textures)
        self._fbo: moderngl.Framebuffer | None = None
        self._fbo_generation = -1

    def framebuffer(self) -> moderngl.Framebuffer:
        """The framebuffer over the current G-buffer targets (rebuilt after a resize)."""
        if self._fbo is None or self._fbo_generation != self.targets.generation:
            if self._fbo is not None:
                self._fbo.release()
            t = self.targets
            self._fbo = self.ctx.framebuffer(
                color_attachments=[t[ALBEDO_ROUGHNESS], t[NORMAL_METALLIC], t[EMISSIVE], t[SPECULAR], t[COAT],
                                   t[MOTION]],
                depth_attachment=t[DEPTH],
            )
            self._fbo_generation = t.generation
        return self._fbo

    def run(self, frame: FrameData) -> None:
        ctx = self.ctx
        fbo = self.framebuffer()
        fbo.use()
        ctx.viewport = (0, 0, *self.targets.size)
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        ctx.enable_only(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        ctx.depth_func = "<"
        prepared: set[int] = set()
        override = override_vector(frame.get(MaterialOverride))
        self.meshes.skins.end_frame()  # the skins no pass drew last frame go
        try:
            for draw in frame.draws:
                self._draw(frame, draw, prepared, override)
        finally:
            ctx.front_face = "ccw"
            ctx.enable_only(moderngl.NOTHING)
            # Sampler objects override a texture's own sampling state on their unit: unbind them,
            # or the next pass's textures on units 0..6 would be read with the materials' samplers.
            ctx.clear_samplers(0, len(MAPS))
        previous = frame.previous_view_projection
        if frame.history and previous is not None and not np.array_equal(previous, frame.view_projection):
            self._sky_motion(frame)  # (a still camera leaves the sky's 0 exact)

    def _sky_motion(self, frame: FrameData) -> None:
        """The camera's motion on the pixels nothing was drawn on (sky_motion.comp)."""
        assert frame.previous_view_projection is not None
        t = self.targets
        size = t.size
        self.gpu.dispatch(
            self.shaders.compute(SKY_MOTION_SHADER), size, textures=[("u_depth", t[DEPTH])],
            images=[(t[MOTION], True, True, 0)],
            uniforms={
                "u_inverse_view_projection": np.linalg.inv(frame.view_projection),
                "u_previous_view_projection": np.asarray(frame.previous_view_projection, dtype=float),
                "u_camera_position": tuple(float(c) for c in frame.camera_position),
                "u_jitter": (2.0 * frame.jitter[0] / size[0], 2.0 * frame.jitter[1] / size[1]),
            },
        )

    def _draw(
        self, frame: FrameData, draw: Draw, prepared: set[int], override: tuple[float, float, float, float]
    ) -> None:
        gpu = self.meshes.get(draw.mesh_key, draw.mesh)
        if gpu.count == 0:
            return
        linear = draw.world[:3, :3]
        det = float(np.linalg.det(linear))
        if not np.isfinite(det) or abs(det) < 1e-30:
            return  # scaled to nothing: no area to draw, no normal matrix
        instanced = draw.instances is not None
        if draw.double_sided:
            self.ctx.disable(moderngl.CULL_FACE)
        else:
            self.ctx.enable(moderngl.CULL_FACE)
        normal_matrix = np.linalg.inv(linear).T
        batch = None
        if instanced:
            assert draw.instances is not None
            batch = self.instances.get(draw.instance_key, draw.instances, draw.instance_version)
        skin, skinned = bind_skin(self.meshes, draw)
        history = frame.history
        if skin is not None:
            skin.bind_previous(current=not history)
        previous_world = draw.previous_world if history and draw.previous_world is not None else draw.world
        for first, count, material in group_ranges(gpu, draw):
            if is_transparent(material, draw.mesh):
                continue  # the transparent pass draws it
            bound = self._material(material, frame)
            alpha_test = float(material.opacity_threshold) > 0.0
            colors = bool(material.vertex_color) and gpu.has_colors
            program = self.shaders.program(
                VERTEX, FRAGMENT,
                {**defines(gpu.has_uvs, gpu.has_tangents, instanced, bound.layout, alpha_test, colors), **skinned,
                 "MOTION_VECTORS": True},
            )
            if id(program) not in prepared:
                set_uniform(program, "u_view_projection", frame.view_projection)
                set_uniform(program, "u_jitter", jitter_uniform(frame, self.targets.size))
                set_uniform(program, "u_previous_view_projection",
                            frame.previous_view_projection if history else frame.view_projection)
                set_uniform(program, "u_override", override)
                prepared.add(id(program))
            set_uniform(program, "u_model", draw.world)
            set_uniform(program, "u_previous_model", previous_world)
            set_uniform(program, "u_normal_matrix", normal_matrix)
            set_uniform(program, "u_handedness", 1.0 if det > 0 else -1.0)
            set_uniform(program, "u_double_sided", bool(draw.double_sided))
            bound.apply(program)
            if batch is None:
                self.ctx.front_face = "ccw" if det > 0 else "cw"
                gpu.vertex_array(self.ctx, program, skin=skin).render(moderngl.TRIANGLES, vertices=count, first=first)
                continue
            for buffer, previous, n, sign in (
                (batch.buffer, batch.previous, batch.positive, 1.0),
                (batch.mirrored, batch.previous_mirrored, batch.count - batch.positive, -1.0),
            ):
                if buffer is None or n == 0:
                    continue
                self.ctx.front_face = "ccw" if det * sign > 0 else "cw"
                vao = gpu.vertex_array(self.ctx, program, buffer, previous=previous if history else None)
                vao.render(moderngl.TRIANGLES, vertices=count, first=first, instances=n)

    def _material(self, m: Material, frame: FrameData) -> _BoundMaterial:
        return self.binder.bind(m, frame)

    def show(self, frame: FrameData, view: str, out: moderngl.Texture) -> None:
        t = self.targets
        defines: dict[str, DefineValue] = {f"VIEW_{choice_define(v.name)}": i for i, v in enumerate(self.views)}
        defines["VIEW"] = f"VIEW_{choice_define(view)}"
        self.gpu.dispatch(
            self.shaders.compute(VIEW_SHADER, defines), t.size,
            textures=[
                ("u_albedo_roughness", t[ALBEDO_ROUGHNESS]),
                ("u_normal_metallic", t[NORMAL_METALLIC]),
                ("u_emissive", t[EMISSIVE]),
                ("u_specular", t[SPECULAR]),
                ("u_coat", t[COAT]),
                ("u_motion", t[MOTION]),
                ("u_depth", t[DEPTH]),
            ],
            images=[(out, False, True, 0)],
            uniforms={"u_motion_scale": (t.size[0] / MOTION_VIEW_PIXELS, t.size[1] / MOTION_VIEW_PIXELS)},
        )

    def release(self) -> None:
        if self._fbo is not None:
            self._fbo.release()
            self._fbo = None


class MaterialBinder:
    """Binds materials' textures (through the renderer's TextureCache) for the programs that read
    gbuffer/maps.glsl: the G-buffer's, and the shadow passes' alpha test. Warns once per missing
    texture key."""

    def __init__(self, textures: tex.TextureCache) -> None:
        self.textures = textures
        self._warned: set[str] = set()

    def bind(self, m: Material, frame: FrameData, names: tuple[str, ...] = MAPS) -> _BoundMaterial:
        """Bind `m`'s textures of inputs `names` to their units and return its layout and uniform values."""
        specular_workflow = m.specular_color is not None
        out = _BoundMaterial(
            albedo=tuple(float(c) for c in m.diffuse_color),
            roughness=float(m.roughness),
            metallic=0.0 if specular_workflow else float(m.metallic),
            emissive=tuple(float(c) for c in m.emissive_color),
            occlusion=float(m.occlusion),
            f0=dielectric_f0(m),
            clearcoat=float(min(max(m.clearcoat, 0.0), 1.0)),
            clearcoat_roughness=float(min(max(m.clearcoat_roughness, 0.0), 1.0)),
            opacity=float(min(max(m.opacity, 0.0), 1.0)),
            opacity_threshold=float(m.opacity_threshold),
        )
        layout: list[MapLayout] = [None] * len(MAPS)
        for slot, name in enumerate(MAPS):
            ref = m.textures.get(name)
            if ref is None or name not in names:
                continue
            if (name == "metallic" and specular_workflow) or (name == "specularColor" and not specular_workflow):
                continue  # UsdPreviewSurface: one workflow's input or the other's, never both
            data = frame.textures.get(ref.texture)
            if data is None:
                if ref.texture not in self._warned:
                    log.warning("no texture %r: %s uses its fallback %s", ref.texture, name, tuple(ref.fallback))
                    self._warned.add(ref.texture)
                out.use_fallback(name, _fallback(ref))
                continue
            if ref.channel not in CHANNELS:
                raise ValueError(f"unknown texture channel {ref.channel!r}; valid: {', '.join(CHANNELS)}")
            texture = self.textures.get(ref.texture, data, decodes_srgb(name, ref, data.srgb))
            texture.use(slot)
            self.textures.sampler(ref.wrap_s, ref.wrap_t).use(slot)
            wraps = (tex.WRAP_MODES.index(ref.wrap_s), tex.WRAP_MODES.index(ref.wrap_t))
            layout[slot] = (CHANNELS.index(ref.channel), *wraps)
            out.scale[slot] = ref.scale
            out.bias[slot] = ref.bias
            rows = uv_transform_rows(ref.uv_transform)
            out.uv_s[slot], out.uv_t[slot] = rows[0], rows[1]
        out.layout = tuple(layout)
        return out


@dataclass(slots=True)
class _BoundMaterial:
    """A material as the G-buffer program reads it: its layout (the program variant) and uniforms."""

    albedo: tuple[float, ...]
    roughness: float
    metallic: float
    emissive: tuple[float, ...]
    occlusion: float
    f0: tuple[float, ...] = (0.04, 0.04, 0.04)
    clearcoat: float = 0.0
    clearcoat_roughness: float = 0.01
    opacity: float = 1.0
    opacity_threshold: float = 0.0
    layout: MaterialLayout = NO_MAPS
    scale: np.ndarray = field(default_factory=lambda: np.ones((len(MAPS), 4)))
    bias: np.ndarray = field(default_factory=lambda: np.zeros((len(MAPS), 4)))
    uv_s: np.ndarray = field(default_factory=lambda: np.tile([1.0, 0.0, 0.0], (len(MAPS), 1)))
    uv_t: np.ndarray = field(default_factory=lambda: np.tile([0.0, 1.0, 0.0], (len(MAPS), 1)))

    def use_fallback(self, name: str, value: tuple[float, float, float]) -> None:
        """Input `name` takes the constant `value` (its texture is missing)."""
        if name == "diffuseColor":
            self.albedo = value
        elif name == "emissiveColor":
            self.emissive = value
        elif name == "roughness":
            self.roughness = value[0]
        elif name == "metallic":
            self.metallic = value[0]
        elif name == "occlusion":
            self.occlusion = value[0]
        elif name == "specularColor":
            self.f0 = value
        elif name == "clearcoat":
            self.clearcoat = value[0]
        elif name == "clearcoatRoughness":
            self.clearcoat_roughness = value[0]
        elif name == "opacity":
            self.opacity = value[0]

    def apply_opacity(self, program: moderngl.Program) -> None:
        """The uniforms of the alpha test alone (the shadow passes' programs)."""
        set_uniform(program, "u_opacity", self.opacity)
        set_uniform(program, "u_opacity_threshold", self.opacity_threshold)
        set_uniform(program, "u_map_scale", self.scale)
        set_uniform(program, "u_map_bias", self.bias)
        set_uniform(program, "u_map_uv_s", self.uv_s)
        set_uniform(program, "u_map_uv_t", self.uv_t)

    def apply(self, program: moderngl.Program) -> None:
        set_uniform(program, "u_albedo", self.albedo)
        set_uniform(program, "u_roughness", self.roughness)
        set_uniform(program, "u_metallic", self.metallic)
        set_uniform(program, "u_emissive", self.emissive)
        set_uniform(program, "u_occlusion", self.occlusion)
        set_uniform(program, "u_f0", self.f0)
        set_uniform(program, "u_clearcoat", self.clearcoat)
        set_uniform(program, "u_clearcoat_roughness", self.clearcoat_roughness)
        set_uniform(program, "u_opacity", self.opacity)
        set_uniform(program, "u_opacity_threshold", self.opacity_threshold)
        set_uniform(program, "u_map_scale", self.scale)
        set_uniform(program, "u_map_bias", self.bias)
        set_uniform(program, "u_map_uv_s", self.uv_s)
        set_uniform(program, "u_map_uv_t", self.uv_t)


def group_ranges(gpu: GpuMesh, draw: Draw) -> list[tuple[int, int, Material]]:
    """(first index, index count, material) of each piece of `draw` (GeomSubset groups, or the whole
    mesh); groups running past the mesh's end are cut to it."""
    groups = draw.mesh.groups
    if groups is None or draw.materials is None:
        return [(0, gpu.count, draw.material)]
    out = []
    triangles = gpu.count // 3
    for i, (first, count) in enumerate(groups):
        first, count = max(int(first), 0), int(count)
        count = min(count, triangles - first)
        if count <= 0:
            continue
        material = draw.materials[i] if i < len(draw.materials) else draw.material
        out.append((3 * first, 3 * count, material))
    return out


def _fallback(ref: TextureRef) -> tuple[float, float, float]:
    """The value a missing texture gives its input: the fallback's rgb, or its one channel as grey."""
    f = [float(c) for c in ref.fallback]
    if ref.channel == "rgb":
        return (f[0], f[1], f[2])
    v = f["rgba".index(ref.channel)] if ref.channel in ("r", "g", "b", "a") else f[0]
    return (v, v, v)
