"""Plain-data components (see each module). Transform is a handle on columnar storage."""

from engine.components.effects import EFFECTS, Lighting, Tonemap, default_effects
from engine.components.render import (
    DEFAULT_MATERIAL,
    Camera,
    DirectionalLight,
    Environment,
    InstanceBatch,
    Material,
    MeshData,
    MeshRenderer,
    PointInstances,
    TextureData,
    TextureRef,
)
from engine.components.scene import Prim, ScriptSpec
from engine.components.transform import Transform, TransformStore

__all__ = [
    "DEFAULT_MATERIAL",
    "EFFECTS",
    "Camera",
    "DirectionalLight",
    "Environment",
    "InstanceBatch",
    "Lighting",
    "Material",
    "MeshData",
    "MeshRenderer",
    "PointInstances",
    "Prim",
    "ScriptSpec",
    "TextureData",
    "TextureRef",
    "Tonemap",
    "Transform",
    "TransformStore",
    "default_effects",
]
