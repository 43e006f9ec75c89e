"""Render data: what to draw, with which material, seen by which camera, lit by which light.

Plain data only. Meshes and materials are assets held by the World by key (``World.meshes``,
``World.materials``); components name them by key, and render/ caches build GPU objects from them.
Colours are linear RGB. Directions follow the entity's world matrix.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(slots=True, eq=False)
class MeshData:
    """Triangle mesh in the entity's local space (an asset, keyed in ``World.meshes``).

    positions: (N, 3) float32 metres. normals: (N, 3) float32 unit vectors.
    uvs: (N, 2) float32 or None. indices: (M, 3) uint32 counter-clockwise triangles.
    version: bumped by whoever edits the arrays, so GPU caches know to re-upload.
    """

    positions: np.ndarray
    normals: np.ndarray
    indices: np.ndarray
    uvs: np.ndarray | None = None
    version: int = 0


@dataclass(slots=True)
class Material:
    """UsdPreviewSurface metallic/roughness values (an asset, keyed in ``World.materials``).

    diffuse_color: linear RGB albedo, each in [0, 1]; default 0.18 grey (UsdPreviewSurface's default).
    metallic: [0, 1], default 0. roughness: perceptual roughness in [0, 1], default 0.5.
    emissive_color: linear RGB radiance added on top, default black.
    """

    diffuse_color: tuple[float, float, float] = (0.18, 0.18, 0.18)
    metallic: float = 0.0
    roughness: float = 0.5
    emissive_color: tuple[float, float, float] = (0.0, 0.0, 0.0)


DEFAULT_MATERIAL = "__default__"


@dataclass(slots=True)
class MeshRenderer:
    """Draw mesh `mesh` with material `material` (keys into World.meshes / World.materials)."""

    mesh: str
    material: str = DEFAULT_MATERIAL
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


@dataclass(slots=True)
class DirectionalLight:
    """Light from infinitely far away along its entity's local -Z (USD DistantLight).

    color: linear RGB tint. illuminance: lux-like scale of the light falling on a surface facing it
    (USD intensity * 2^exposure), default 3. angle: angular diameter in degrees, default 0.53 (the sun).
    """

    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    illuminance: float = 3.0
    angle: float = 0.53
