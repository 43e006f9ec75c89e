"""Write the scale benchmark's scenes (issue 18): N distinct box meshes on a grid, 16 materials, one
sun, a camera orbiting the grid with the built-in Orbit script; or N Cube prims each with a Rotator.

    python tools/scale_scene.py OUT.usda [--boxes 10000] [--cubes]

Each box is a Mesh of its own (8 points, 6 quads, points differing per box: nothing instances or
shares), written through Sdf in one change block, so writing 10,000 takes a second.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from pxr import Gf, Sdf, Usd, UsdGeom, Vt

MATERIALS = 16
COUNTS = Vt.IntArray([4] * 6)
INDICES = Vt.IntArray([0, 1, 3, 2, 4, 6, 7, 5, 0, 4, 5, 1, 2, 3, 7, 6, 0, 2, 6, 4, 1, 5, 7, 3])


def write_scene(path: Path, boxes: int, *, cubes: bool = False) -> Path:
    """The scene of `boxes` distinct box meshes (or, `cubes`, Cube prims with a Rotator each)."""
    layer = Sdf.Layer.CreateNew(str(path))
    stage = Usd.Stage.Open(layer)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    side = max(1, math.ceil(math.sqrt(boxes)))
    spacing = 1.5
    extent = side * spacing
    with Sdf.ChangeBlock():
        _prim(layer, "/World", "Xform")
        _prim(layer, "/World/Looks", "Scope")
        for m in range(MATERIALS):
            material = _prim(layer, f"/World/Looks/M{m}", "Material")
            shader = _prim(layer, f"/World/Looks/M{m}/Surface", "Shader")
            _attr(shader, "info:id", Sdf.ValueTypeNames.Token, "UsdPreviewSurface", uniform=True)
            hue = m / MATERIALS
            color = Gf.Vec3f(0.5 + 0.5 * math.cos(6.283 * hue), 0.5 + 0.5 * math.cos(6.283 * (hue + 0.33)),
                             0.5 + 0.5 * math.cos(6.283 * (hue + 0.67)))
            _attr(shader, "inputs:diffuseColor", Sdf.ValueTypeNames.Color3f, color)
            _attr(shader, "inputs:roughness", Sdf.ValueTypeNames.Float, 0.3 + 0.6 * (m % 4) / 3)
            out = Sdf.AttributeSpec(shader, "outputs:surface", Sdf.ValueTypeNames.Token)
            surface = Sdf.AttributeSpec(material, "outputs:surface", Sdf.ValueTypeNames.Token)
            surface.connectionPathList.explicitItems = [out.path]
        _prim(layer, "/World/Boxes", "Xform")
        for i in range(boxes):
            x, z = (i % side) * spacing - extent / 2, (i // side) * spacing - extent / 2
            h = 0.3 + 0.7 * ((i * 7919) % 101) / 100.0  # a height of its own: every mesh is distinct
            prim_path = f"/World/Boxes/B{i}"
            if cubes:
                spec = _prim(layer, prim_path, "Cube")
                _attr(spec, "size", Sdf.ValueTypeNames.Double, 1.0)
                _attr(spec, "engine:scripts", Sdf.ValueTypeNames.StringArray, Vt.StringArray(["Rotator"]))
            else:
                spec = _prim(layer, prim_path, "Mesh")
                _attr(spec, "subdivisionScheme", Sdf.ValueTypeNames.Token, "none", uniform=True)
                _attr(spec, "faceVertexCounts", Sdf.ValueTypeNames.IntArray, COUNTS)
                _attr(spec, "faceVertexIndices", Sdf.ValueTypeNames.IntArray, INDICES)
                points = Vt.Vec3fArray([Gf.Vec3f(a * 0.5, b * h, c * 0.5) for a in (-1, 1) for b in (0, 1)
                                        for c in (-1, 1)])
                _attr(spec, "points", Sdf.ValueTypeNames.Point3fArray, points)
            _attr(spec, "xformOp:translate", Sdf.ValueTypeNames.Double3, Gf.Vec3d(x, 0, z))
            _attr(spec, "xformOpOrder", Sdf.ValueTypeNames.TokenArray, Vt.TokenArray(["xformOp:translate"]),
                  uniform=True)
            spec.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=["MaterialBindingAPI"]))
            binding = Sdf.RelationshipSpec(spec, "material:binding")
            binding.targetPathList.explicitItems = [Sdf.Path(f"/World/Looks/M{i % MATERIALS}")]
        sun = _prim(layer, "/World/Sun", "DistantLight")
        _attr(sun, "inputs:intensity", Sdf.ValueTypeNames.Float, 3.0)
        _attr(sun, "xformOp:rotateXYZ", Sdf.ValueTypeNames.Float3, Gf.Vec3f(-50, 30, 0))
        _attr(sun, "xformOpOrder", Sdf.ValueTypeNames.TokenArray, Vt.TokenArray(["xformOp:rotateXYZ"]), uniform=True)
        camera = _prim(layer, "/World/Camera", "Camera")
        _attr(camera, "engine:scripts", Sdf.ValueTypeNames.StringArray, Vt.StringArray(["Orbit"]))
        _attr(camera, "engine:Orbit:distance", Sdf.ValueTypeNames.Double, float(extent))
        _attr(camera, "engine:Orbit:pitch", Sdf.ValueTypeNames.Double, 35.0)
        _attr(camera, "engine:Orbit:speed", Sdf.ValueTypeNames.Double, 10.0)
        _attr(camera, "clippingRange", Sdf.ValueTypeNames.Float2, Gf.Vec2f(0.1, 10 * extent))
    layer.Save()
    return path


def _prim(layer: Sdf.Layer, path: str, type_name: str) -> Sdf.PrimSpec:
    spec = Sdf.CreatePrimInLayer(layer, path)
    spec.specifier = Sdf.SpecifierDef
    spec.typeName = type_name
    return spec


def _attr(spec: Sdf.PrimSpec, name: str, type_name: Sdf.ValueTypeName, value: object, uniform: bool = False) -> None:
    attribute = Sdf.AttributeSpec(spec, name, type_name, variability=Sdf.VariabilityUniform if uniform else
                                  Sdf.VariabilityVarying)
    attribute.default = value


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--boxes", type=int, default=10_000)
    parser.add_argument("--cubes", action="store_true", help="Cube prims with a Rotator each instead of meshes")
    args = parser.parse_args()
    write_scene(args.out, args.boxes, cubes=args.cubes)


if __name__ == "__main__":
    main()
