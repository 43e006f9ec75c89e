"""Render data: what to draw, with which material, seen by which camera, lit by which light.

Plain data only. Meshes, materials and decoded textures are assets held by the World by key
(``World.meshes``, ``World.materials``, ``World.textures``); components name them by key, and
render/ caches build GPU objects from them. Colours are linear RGB. Directions follow the entity's
world matrix.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: Edits of what decides the draws: bumped by every field assignment of a MeshData, Material or
#: MeshRenderer (creation included), by every change of World.meshes / World.materials and of the
#: World's entities or components (engine/world.py). RenderSystem re-plans its draws only when it
#: moved, so a steady frame reads no component of any entity (engine/systems/render.py).
DRAW_EDITS = [0]


def _counted_setattr(self: Any, name: str, value: Any) -> None:
    object.__setattr__(self, name, value)
    DRAW_EDITS[0] += 1


@dataclass(slots=True, eq=False)
class MeshData:
    """Triangle mesh in the entity's local space (an asset, keyed in ``World.meshes``).

    positions: (N, 3) float32 metres. normals: (N, 3) float32 unit vectors.
    uvs: (N, 2) float32 or None. indices: (M, 3) uint32 counter-clockwise triangles.
    tangents: (N, 4) float32 (xyz unit tangent along +u, w = handedness +-1) or None (the renderer
    derives them per pixel). groups: (first triangle, triangle count) ranges drawn with their own
    materials (USD GeomSubsets), in the order of ``MeshRenderer.materials``; None: one group.
    colors: (N, 4) float32 linear RGB and opacity per vertex (USD ``primvars:displayColor`` and
    ``displayOpacity``, or the primvar a material's UsdPrimvarReader names), or None; a material
    with ``vertex_color`` reads them.
    version: bumped by whoever edits the arrays, so GPU caches know to re-upload.
    """

    __setattr__ = _counted_setattr

    positions: np.ndarray
    normals: np.ndarray
    indices: np.ndarray
    uvs: np.ndarray | None = None
    tangents: np.ndarray | None = None
    groups: list[tuple[int, int]] | None = None
    colors: np.ndarray | None = None
    version: int = 0


@dataclass(slots=True, eq=False)
class TextureData:
    """A decoded image (an asset, keyed in ``World.textures`` by its resolved file path).

    pixels: (H, W, C) with C in 1..4, row 0 at the TOP of the image (as files store it); uint8 for
    8-bit files, float32 for HDR ones. srgb: whether the file's values are sRGB-encoded (8-bit
    colour images usually are; the material's TextureRef.color_space decides how they are read).
    version: bumped when the file is decoded again, so GPU caches re-upload.
    """

    pixels: np.ndarray
    srgb: bool = True
    version: int = 0


@dataclass(slots=True)
class TextureRef:
    """One UsdUVTexture read by a material input (UsdPreviewSurface spelling in comments).

    texture: key into ``World.textures`` (the resolved file path). channel: which output the input
    reads: ``rgb``, ``r``, ``g``, ``b`` or ``a``. color_space: ``auto`` / ``raw`` / ``sRGB``
    (sourceColorSpace; auto = sRGB for 8-bit colour inputs, raw otherwise). wrap_s / wrap_t:
    ``repeat`` / ``mirror`` / ``clamp`` / ``black``. scale, bias: (4,) applied as value * scale +
    bias after decoding (UsdUVTexture inputs:scale / inputs:bias). fallback: (4,) used where the
    file is missing. uv_set: the primvar the UsdPrimvarReader names (varname), e.g. ``st``.
    uv_transform: UsdTransform2d as (scale_u, scale_v, rotation_degrees, translate_u, translate_v),
    applied as in UsdTransform2d: scale, then rotate, then translate.
    """

    texture: str
    channel: str = "rgb"
    color_space: str = "auto"
    wrap_s: str = "repeat"
    wrap_t: str = "repeat"
    scale: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    bias: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    fallback: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    uv_set: str = "st"
    uv_transform: tuple[float, float, float, float, float] = (1.0, 1.0, 0.0, 0.0, 0.0)


@dataclass(slots=True)
class Material:
    """UsdPreviewSurface metallic/roughness values (an asset, keyed in ``World.materials``).

    diffuse_color: linear RGB albedo, each in [0, 1]; default 0.18 grey (UsdPreviewSurface's default).
    metallic: [0, 1], default 0. roughness: perceptual roughness in [0, 1], default 0.5.
    emissive_color: linear RGB radiance added on top, default black.
    occlusion: [0, 1] ambient occlusion baked in the material, default 1 (none).
    opacity: [0, 1], default 1 (opaque). opacity_threshold: [0, 1]; above 0 the surface is cut
    out (alpha-tested) where opacity is below it, and otherwise opaque (UsdPreviewSurface 2.5).
    specular_color: linear RGB reflectance at normal incidence of the specular workflow
    (``useSpecularWorkflow = 1``; metallic is then unused), or None for metallic/roughness.
    clearcoat, clearcoat_roughness: the weight [0, 1] and perceptual roughness of a second,
    dielectric specular lobe on top (UsdPreviewSurface ``clearcoat``, ``clearcoatRoughness``).
    ior: index of refraction of the dielectric (its f0 = ((ior - 1) / (ior + 1))^2).
    transmission: [0, 1], how much of what is not reflected passes through (glass: MaterialX
    ``transmission``, Omniverse OmniGlass), refracting what is behind; transmission_color: linear
    RGB tint of what passes (MaterialX ``transmission_color``, OmniGlass ``glass_color``).
    vertex_color: diffuseColor and opacity come from the mesh's per-vertex colours
    (``MeshData.colors``; a UsdPrimvarReader feeding diffuseColor, or a gprim's own displayColor)
    times the constants, where the mesh has them.
    textures: input name (``diffuseColor``, ``metallic``, ``roughness``, ``normal``, ``occlusion``,
    ``emissiveColor``, ``opacity``, ``specularColor``, ``clearcoat``, ``clearcoatRoughness``) -> the
    texture that replaces the constant. A ``normal`` texture is a tangent-space normal map (values
    in [0, 1] remapped by its scale/bias, typically 2 and -1).
    """

    __setattr__ = _counted_setattr

    diffuse_color: tuple[float, float, float] = (0.18, 0.18, 0.18)
    metallic: float = 0.0
    roughness: float = 0.5
    emissive_color: tuple[float, float, float] = (0.0, 0.0, 0.0)
    occlusion: float = 1.0
    opacity: float = 1.0
    opacity_threshold: float = 0.0
    specular_color: tuple[float, float, float] | None = None
    clearcoat: float = 0.0
    clearcoat_roughness: float = 0.01
    ior: float = 1.5
    transmission: float = 0.0
    transmission_color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    vertex_color: bool = False
    textures: dict[str, TextureRef] = field(default_factory=dict)


DEFAULT_MATERIAL = "__default__"


@dataclass(slots=True)
class MeshRenderer:
    """Draw mesh `mesh` with material `material` (keys into World.meshes / World.materials).

    materials: one material key per ``MeshData.groups`` entry (GeomSubsets), or None.
    double_sided: draw back faces too (USD doubleSided), default False (back faces culled).
    """

    __setattr__ = _counted_setattr

    mesh: str
    material: str = DEFAULT_MATERIAL
    visible: bool = True
    materials: list[str] | None = None
    double_sided: bool = False


@dataclass(slots=True, eq=False)
class InstanceBatch:
    """Copies of one mesh drawn in one instanced draw (a PointInstancer prototype's mesh).

    matrices: (N, 4, 4) float32 instance -> instancer-entity transforms (mathematical convention,
    column vectors). mesh, material, materials, double_sided: as in MeshRenderer.
    version: bumped when `matrices` change, so GPU caches re-upload.
    """

    mesh: str
    matrices: np.ndarray
    material: str = DEFAULT_MATERIAL
    materials: list[str] | None = None
    double_sided: bool = False
    version: int = 0


@dataclass(slots=True)
class PointInstances:
    """The instanced draws of a PointInstancer entity, placed relative to its world matrix."""

    batches: list[InstanceBatch] = field(default_factory=list)
    visible: bool = True


@dataclass(slots=True)
class Camera:
    """Perspective camera looking down its entity's local -Z, +Y up (USD and OpenGL convention).

    vertical_fov: radians, in (0, pi); default 0.8 (about 46 degrees).
    near, far: clipping distances in metres, 0 < near < far.
    aspect: width / height of the film, or None to follow the output size.
    """

    vertical_fov: float = 0.8
    near: float = 0.1
    far: float = 1000.0
    aspect: float | None = None
    exposure: float = 0.0
    """USD ``exposure``: stops, the image is scaled by 2^exposure. Default 0."""
    exposure_iso: float = 100.0
    """USD ``exposure:iso``: sensor sensitivity, ISO. Default 100."""
    exposure_time: float = 1.0
    """USD ``exposure:time``: shutter time in seconds. Default 1."""
    exposure_f_stop: float = 1.0
    """USD ``exposure:fStop``: the f-number used for exposure. Default 1."""
    exposure_responsivity: float = 1.0
    """USD ``exposure:responsivity``: sensor response scale. Default 1."""
    exposure_authored: bool = False
    """Whether the USD camera authors any of the exposure attributes above (the loader then exposes
    it in ``tonemap.exposure_mode = "camera"``; engine/scene/camera.py). Default False."""
    f_stop: float = 0.0
    """USD ``fStop``: lens aperture for depth of field, 0 = pinhole (no defocus). Default 0."""
    focus_distance: float = 0.0
    """USD ``focusDistance`` in metres. Default 0."""
    cut: bool = False
    """A camera cut this frame (a teleport, a switch of shot): set it, and the next frame drawn
    reprojects nothing of the one before (TAA, SSR and SSAO start again); RenderSystem clears it
    once that frame is drawn. Default False."""


@dataclass(slots=True)
class DirectionalLight:
    """Light from infinitely far away along its entity's local -Z (USD DistantLight).

    color: linear RGB tint. illuminance: lux-like scale of the light falling on a surface facing it
    (USD intensity * 2^exposure), default 3. angle: angular diameter in degrees, default 0.53 (the sun).
    """

    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    illuminance: float = 3.0
    angle: float = 0.53


#: LocalLight.shape values (UsdLux SphereLight, RectLight, DiskLight, CylinderLight).
LIGHT_SHAPES = ("sphere", "rect", "disk", "cylinder")


@dataclass(slots=True)
class LocalLight:
    """A light at a place (UsdLux SphereLight, RectLight, DiskLight, CylinderLight), in its
    entity's frame: a rect or a disk lies in the local XY plane and emits along -Z; a sphere
    emits all around; a cylinder lies along the local X axis and emits all around it.

    color: linear RGB (times the blackbody tint of colorTemperature when enabled). intensity:
    USD ``intensity * 2^exposure``: the emitted radiance is ``intensity * color``, divided by
    the light's area when `normalize` (UsdLux ``inputs:normalize``). radius, width, height,
    length: sizes in the entity's units (scaled by its world matrix). point: ``treatAsPoint`` /
    ``treatAsLine``: a sphere with no size (of the power its radius gives), a line.
    shaping: the prim has UsdLux ShapingAPI: `cone_angle` (degrees off -Z, half-angle), its
    `cone_softness`, `focus` and `focus_tint` apply (UsdLux's definitions). ies: a normalised
    candela profile by angle off -Z (0..180 degrees, evenly spaced), or None.
    diffuse, specular: UsdLux's non-physical multipliers. shadows: ``engine:light:shadows``
    (None: the renderer's budget decides). range: ``engine:light:range`` in metres (None: from
    the intensity).
    """

    shape: str = "sphere"
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    intensity: float = 1.0
    normalize: bool = False
    radius: float = 0.5
    width: float = 1.0
    height: float = 1.0
    length: float = 1.0
    point: bool = False
    shaping: bool = False
    cone_angle: float = 90.0
    cone_softness: float = 0.0
    focus: float = 0.0
    focus_tint: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ies: tuple[float, ...] | None = None
    diffuse: float = 1.0
    specular: float = 1.0
    shadows: bool | None = None
    range: float | None = None


@dataclass(slots=True)
class Environment:
    """The light arriving from far away in every direction (USD DomeLight): the sky of the scene.

    texture: key into ``World.textures`` of a lat-long (equirectangular) HDR image, or None for a
    uniform environment of `color`. color: linear RGB tint (radiance when untextured).
    intensity: scale of the radiance (USD intensity * 2^exposure), default 1.
    At most one per world is used (the first); the entity's rotation turns the sky.
    """

    texture: str | None = None
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    intensity: float = 1.0


@dataclass(slots=True, eq=False)
class Skin:
    """The mesh of this entity is deformed by a UsdSkel skeleton (linear blend or dual-quaternion
    skinning, on the GPU; subdivision surfaces on the CPU); written at load (engine/scene/skel.py), posed by
    engine.systems.skinning.update_skins.

    joints: (N, 4) int32 indices into `matrices` of the 4 joints that move each MeshData vertex
    (more influences are cut to the 4 heaviest, fewer padded with weight 0). weights: (N, 4)
    float32, each row non-negative and summing to 1. matrices: (J, 4, 4) float32 skinning
    transforms of the skeleton's joints (mathematical convention, column vectors): bind-pose
    skeleton space -> posed skeleton space (UsdSkel's ``inverse(bind) * skelSpaceJoint``).
    geom_bind: (4, 4) float64 the mesh's ``primvars:skel:geomBindTransform``, applied to its points
    before the joints. skel_to_mesh: (4, 4) float64 skeleton space -> the mesh entity's own space
    (UsdSkel ignores the skinned mesh's transform: points land where the Skeleton's transform puts
    them, so the renderer draws with the entity's world matrix times this). bounds: (2, 3) float64
    box of the posed mesh in skeleton space (shadow and culling bounds). dual_quaternion:
    ``skel:skinningMethod = "dualQuaternion"``. on_gpu: False for a subdivision surface, whose
    skinned cage is refined on the CPU into its MeshData each pose (skinning its refined vertices
    would not be what USD means); its joints and weights are then unused placeholders. version:
    bumped whenever `matrices`, `skel_to_mesh` or `bounds` change, so GPU copies and shadow caches
    follow. key: the mesh prim's path (GPU
    caches). binding: the scene side's handle on the UsdSkel queries (engine.scene.skel.SkelBinding),
    None for a skin made by hand (it is then never re-posed).
    """

    joints: np.ndarray
    weights: np.ndarray
    matrices: np.ndarray
    geom_bind: np.ndarray = field(default_factory=lambda: np.eye(4))
    skel_to_mesh: np.ndarray = field(default_factory=lambda: np.eye(4))
    bounds: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))
    dual_quaternion: bool = False
    on_gpu: bool = True
    version: int = 0
    key: str = ""
    binding: Any = None
