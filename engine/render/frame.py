"""FrameData: everything the renderer needs for one frame, extracted from the World by RenderSystem.

Plain data (STYLE.md 3 and 5): the renderer never sees the World, RenderSystem never sees GL.
Matrices are numpy float64 (4, 4) in the mathematical convention (column vectors, ``p' = M @ p``,
stored row-major); passes transpose them when writing GL uniforms (``m.T.astype('f4').tobytes()``).
World space is right-handed, +Y up, metres; the camera looks down its local -Z (OpenGL / USD).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np

from engine.components.render import Camera, Material, MeshData, Skin, TextureData
from engine.settings import Effect

S = TypeVar("S")


def _eye() -> np.ndarray:
    return np.eye(4)


@dataclass(slots=True)
class LightData:
    """One directional light as the lighting pass shades it.

    direction: (3,) world-space unit vector from the surface toward the light (the light's world +Z).
    radiance: (3,) linear RGB, color * illuminance: the irradiance it gives a surface facing it.
    angle: angular diameter in degrees (DirectionalLight.angle).
    """

    direction: np.ndarray
    radiance: np.ndarray
    angle: float = 0.53


@dataclass(slots=True)
class LocalLightData:
    """One local light as the lights pass packs it, in world space, metres.

    shape: ``point``, ``sphere``, ``rect``, ``disk`` or ``cylinder``. position: (3,) centre.
    axes: (3, 3) world directions, columns x, y, z of the light's frame, unit length (a rect or a
    disk spans x and y and emits along -z; a cylinder lies along x). size: (3,) metres: the radius
    (sphere, disk), the half width and half height (rect), the half length and the radius
    (cylinder). radiance: (3,) linear RGB emitted radiance; for a point, the radiant intensity
    (radiance times projected area) instead. range: metres beyond which it adds nothing.
    cone: (cos of the cut-off angle, cos of the angle the soft edge starts at, focus) or None for no
    cone. focus_tint: (3,) linear RGB. ies: the profile (LocalLight.ies) or None. diffuse,
    specular: multipliers. shadows: LocalLight.shadows. key: the entity's prim path (caches).
    """

    shape: str
    position: np.ndarray
    axes: np.ndarray
    size: np.ndarray
    radiance: np.ndarray
    range: float
    cone: tuple[float, float, float] | None = None
    focus_tint: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ies: tuple[float, ...] | None = None
    diffuse: float = 1.0
    specular: float = 1.0
    shadows: bool | None = None
    key: str = ""


@dataclass(slots=True)
class Draw:
    """One mesh placed at `world`, or `instances` copies of it (one instanced draw).

    mesh_key: the mesh's key, under which the GPU copy is cached. world: (4, 4) float64
    object-to-world matrix (for instances: the instancer entity's). material: the material of the
    whole mesh, or of groups that have none in `materials`. materials: one material per
    ``mesh.groups`` entry (GeomSubsets), or None to draw the mesh in one piece with `material`.
    double_sided: back faces are drawn too, shaded with the flipped normal.
    instances: (N, 4, 4) float32 instance-to-entity matrices, or None for one copy.
    instance_key: cache key of the instance matrices on the GPU (unique per batch), with
    instance_version: bumped when they change (InstanceBatch.version).
    skin: the entity's Skin (UsdSkel; never with instances): the mesh is skinned on the GPU, `world`
    then places its skeleton space (the entity's world matrix times ``Skin.skel_to_mesh``).
    previous_world: (4, 4) `world` as the previous frame drew it, for the motion vectors; None: the
    same as `world` (not moved, or not known). Previous instance matrices and skinned poses are
    kept on the GPU side (engine/render/meshes.py).
    """

    mesh_key: str
    mesh: MeshData
    world: np.ndarray
    material: Material
    materials: list[Material] | None = None
    double_sided: bool = False
    instances: np.ndarray | None = None
    instance_key: str = ""
    instance_version: int = 0
    skin: Skin | None = None
    previous_world: np.ndarray | None = None


@dataclass(slots=True)
class EnvironmentData:
    """The environment lighting the frame (an Environment component, or the Lighting ambient).

    key: the texture's key in `textures` (World.textures), or None for a uniform environment.
    texture: the lat-long image (None when uniform). radiance: (3,) linear RGB factor on the image
    (color * intensity), or the uniform radiance. from_world: (3, 3) rotation taking world
    directions to the environment's own frame (the transpose of its entity's rotation).
    """

    key: str | None = None
    texture: TextureData | None = None
    radiance: np.ndarray = field(default_factory=lambda: np.ones(3))
    from_world: np.ndarray = field(default_factory=lambda: np.eye(3))


@dataclass(slots=True)
class FrameData:
    """One frame to draw. The defaults draw nothing: a frame of the default ambient environment.

    view: (4, 4) world-to-view. projection: (4, 4) view-to-clip (OpenGL clip space, z in [-1, 1]).
    camera_position: (3,) world, metres. near, far: clip distances in metres.
    camera: the Camera (its exposure attributes drive the tonemap pass).
    settings: the settings of the passes, by type (engine/settings.py): an Effect type is present
    when its effect is on for this frame; :meth:`get` gives the defaults of an always-on type that
    is absent. previous_view_projection: (4, 4) world-to-clip of the previous frame drawn from the
    same camera at the same size, or None when there is none (the first frame, another camera, a
    resize): what reprojects into last frame's image falls back.
    lights: directional lights. local_lights: the lights with a place. draws: what to draw, in
    order. environment: what lights it from afar (None: the Lighting ambient as a uniform
    environment). textures: World.textures (images materials and the environment name by key).
    mesh_keys: every key of World.meshes; the mesh cache releases GPU meshes whose key is not in it
    (None keeps them all). The texture cache does the same with the keys of `textures`.
    cut: there is no previous frame to reproject (the first frame, a camera cut or teleport, another
    camera, a resize): temporal passes (TAA) start again from this frame, and the motion vectors are
    0. True by default, so a FrameData made by hand is a frame of its own; RenderSystem sets it
    False when the previous frame drew the same camera (and then previous_view_projection is set).
    jitter: (2,) where this frame samples each pixel, in pixels from its centre (x right, y up;
    engine/render/taa.py's sequence; (0, 0): the centre). `projection` stays unjittered:
    the raster passes that write the G-buffer's depth, the sky and the transparent surfaces apply it
    (:meth:`jittered_view_projection`), the shadow maps and the screen-space passes do not.
    dt: seconds since the previous frame (what adapts over time, such as the automatic exposure,
    moves by it; 0 for a still).
    """

    view: np.ndarray = field(default_factory=_eye)
    projection: np.ndarray = field(default_factory=_eye)
    camera_position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    near: float = 0.1
    far: float = 1000.0
    camera: Camera = field(default_factory=Camera)
    settings: dict[type, Any] = field(default_factory=dict)
    previous_view_projection: np.ndarray | None = None
    lights: list[LightData] = field(default_factory=list)
    local_lights: list[LocalLightData] = field(default_factory=list)
    draws: list[Draw] = field(default_factory=list)
    environment: EnvironmentData | None = None
    textures: dict[str, TextureData] = field(default_factory=dict)
    mesh_keys: frozenset[str] | None = None
    dt: float = 0.0
    cut: bool = True
    jitter: tuple[float, float] = (0.0, 0.0)

    @property
    def view_projection(self) -> np.ndarray:
        """(4, 4) world-to-clip, projection @ view."""
        return self.projection @ self.view

    @property
    def history(self) -> bool:
        """Whether this frame may reproject into the previous one: not a cut, and the previous
        view-projection known."""
        return not self.cut and self.previous_view_projection is not None

    def jittered_view_projection(self, size: tuple[int, int]) -> np.ndarray:
        """(4, 4) world-to-clip with this frame's jitter for an image of `size` (width, height)."""
        return jitter_matrix(self.jitter, size) @ self.view_projection

    def get(self, cls: type[S]) -> S | None:
        """This frame's settings of type `cls`: None for an Effect that is off, the defaults for an
        always-on settings type the frame does not hold."""
        found = self.settings.get(cls)
        if found is None and not issubclass(cls, Effect):
            return cls()
        return found


def perspective(vertical_fov: float, aspect: float, near: float, far: float) -> np.ndarray:
    """(4, 4) OpenGL perspective projection (gluPerspective): view space -> clip space.

    vertical_fov: radians in (0, pi). aspect: width / height. near, far: metres, 0 < near < far.
    Maps view-space z = -near to NDC z = -1 and z = -far to +1.
    """
    if not 0.0 < vertical_fov < math.pi:
        raise ValueError(f"vertical_fov must be in (0, pi) radians, got {vertical_fov}")
    if not 0.0 < near < far:
        raise ValueError(f"need 0 < near < far, got near={near}, far={far}")
    if aspect <= 0.0:
        raise ValueError(f"aspect must be > 0, got {aspect}")
    f = 1.0 / math.tan(vertical_fov / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def jitter_matrix(jitter: tuple[float, float], size: tuple[int, int]) -> np.ndarray:
    """(4, 4) clip-space translation after which each pixel of an image of `size` (width, height)
    samples the scene `jitter` pixels (x right, y up) from its centre: clip x += -2 jitter_x / width
    * w (so NDC moves by that much), likewise y."""
    m = np.eye(4)
    m[0, 3] = -2.0 * float(jitter[0]) / float(size[0])
    m[1, 3] = -2.0 * float(jitter[1]) / float(size[1])
    return m


def gl_matrix(m: np.ndarray) -> bytes:
    """Bytes of a (4, 4) or (3, 3) mathematical matrix as a GL mat4/mat3 uniform (column-major float32)."""
    return np.ascontiguousarray(m.T, dtype="f4").tobytes()
