"""Plain-data components (see each module). Transform is a handle on columnar storage."""

from engine.components.effects import EFFECTS, Lighting, Tonemap, default_effects
from engine.components.render import (
    DEFAULT_MATERIAL,
    Camera,
    DirectionalLight,
    Material,
    MeshData,
    MeshRenderer,
)
from engine.components.scene import Prim
from engine.components.transform import Transform, TransformStore

__all__ = [
    "DEFAULT_MATERIAL",
    "EFFECTS",
    "Camera",
    "DirectionalLight",
    "Lighting",
    "Material",
    "MeshData",
    "MeshRenderer",
    "Prim",
    "Tonemap",
    "Transform",
    "TransformStore",
    "default_effects",
]
