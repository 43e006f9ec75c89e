"""Plain-data components (see each module). Transform is a handle on columnar storage."""

from engine.components.effects import IBL, SSAO, SSR, Lighting, MaterialOverride, Shadows, Sky, Tonemap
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
    Skin,
    TextureData,
    TextureRef,
)
from engine.components.scene import Prim, ScriptSpec
from engine.components.transform import Transform, TransformStore

__all__ = [
    "DEFAULT_MATERIAL",
    "Camera",
    "DirectionalLight",
    "IBL",
    "Environment",
    "InstanceBatch",
    "Lighting",
    "Material",
    "MaterialOverride",
    "MeshData",
    "MeshRenderer",
    "PointInstances",
    "SSAO",
    "SSR",
    "Prim",
    "ScriptSpec",
    "Shadows",
    "Skin",
    "Sky",
    "TextureData",
    "TextureRef",
    "Tonemap",
    "Transform",
    "TransformStore",
]
