"""One prim -> its components: the per-prim step of loading, with the caches a load shares.

:class:`Converter` holds what a whole load shares (decoded textures, materials read, meshes read,
warnings already given) and turns one prim into the components its entity carries
(:meth:`Converter.components`). It does not walk the stage, make entities or handle transforms:
engine/scene/load.py does, and the hot-reload reconcile step can call the same method for the prims
that changed.

Per prim type:

- Mesh and the implicit surfaces (Sphere, Cube, Cylinder, Cone, Capsule, Plane) -> MeshRenderer.
  The mesh key is the prim path, or for a prim inside an instance (an instance proxy) the path of
  the prim in its prototype (``/__Prototype_1/Geom``), so every instance names one MeshData and the
  GPU uploads it once. The material key is the bound material's path (the same rule for a
  material inside an instance; its UsdPreviewSurface read once per key), else the gprim's
  ``displayColor`` attribute path, else DEFAULT_MATERIAL.
  GeomSubsets of the ``materialBind`` family give MeshData.groups and MeshRenderer.materials.
  A Mesh a UsdSkel skeleton deforms gets a Skin too (engine/scene/skel.py).
- Camera -> Camera plus the default effect settings with the prim's ``engine:`` overrides.
- DistantLight -> DirectionalLight; DomeLight -> Environment (of several, one: lights.DomeChoice); other
  lights warn (engine/scene/lights.py).
- PointInstancer -> PointInstances (engine/scene/instancing.py); its prototypes are not entities.
- Any prim with ``engine:scripts`` -> ScriptSpec (engine/scene/engine_data.py).
- Other gprims (Points, BasisCurves, NurbsPatch...): one warning per type, no component.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pxr import Tf, UsdGeom, UsdLux, UsdShade

from engine.components.render import DEFAULT_MATERIAL, MeshRenderer
from engine.scene import lights, primitives, usd_log
from engine.scene.camera import read_camera
from engine.scene.engine_data import read_engine_data
from engine.scene.instancing import point_instances
from engine.scene.material import MaterialInfo, bound_material, display_color_material, read_material
from engine.scene.materialx import MaterialXReader, referenced_document, usd_surface_shader
from engine.scene.mdl import mdl_surface_shader, read_mdl
from engine.scene.mesh import MeshRead, read_mesh
from engine.scene.problems import Problems
from engine.scene.skel import SkelScene
from engine.scene.subdiv import RefinerCache
from engine.scene.textures import Textures
from engine.scene.usd_text import safe_text
from engine.settings import Catalog
from engine.world import World

log = logging.getLogger(__name__)


@dataclass(slots=True)
class PrimResult:
    """What one prim becomes: its components, and whether the walk skips its children
    (a PointInstancer's prototypes are drawn through it, not as entities)."""

    components: list[Any] = field(default_factory=list)
    prune: bool = False


class Converter:
    """Turns prims of `stage` into components for `world` (see the module docstring)."""

    def __init__(
        self,
        stage: Any,
        world: World,
        time: Any,
        up_axis: str,
        meters_per_unit: float,
        problems: Problems,
        catalog: Catalog,
        subdivision_level: int | None = None,
        refiners: RefinerCache | None = None,
    ) -> None:
        self.stage = stage
        #: The level of every subdivision surface (None: the prim's engine:subdivision:level, else
        #: the default rule of engine/scene/subdiv.py), and the refinement topology shared by meshes
        #: (pass a LoadedScene's to re-convert a mesh whose points changed without refining again).
        self.subdivision_level = subdivision_level
        self.refiners = refiners if refiners is not None else RefinerCache()
        #: The settings types a camera gets (engine/settings.py).
        self.catalog = catalog
        self.world = world
        self.time = time
        self.up_axis = up_axis
        self.meters_per_unit = meters_per_unit
        self.problems = problems
        self.textures = Textures(world, problems)
        #: Which DomeLight is the environment (engine/scene/lights.py).
        self.domes = lights.DomeChoice(stage, time, self.textures, problems)
        #: material prim path (or binding target into a .mtlx document) -> what was read (None: not
        #: readable, displayColor instead)
        self.materials: dict[str, MaterialInfo | None] = {}
        #: MaterialX documents and networks (engine/scene/materialx.py)
        self.mtlx = MaterialXReader(self.textures, problems, time)
        #: mesh key -> what was read (None: not drawable, warned)
        self.meshes: dict[str, MeshRead | None] = {}
        #: prim paths of the cameras converted, in order
        self.cameras: list[str] = []
        #: The UsdSkel bindings of the stage, found when a mesh asks (engine/scene/skel.py)
        self.skel = SkelScene(stage, time, problems)

    # -- dispatch -----------------------------------------------------------------------------------

    def components(self, prim: Any, visible: bool | None = None) -> PrimResult:
        """The components of `prim`'s entity (its Prim and Transform are the caller's).

        `visible`: the prim's inherited visibility when the caller tracks it, else it is computed.
        A prim whose data USD cannot read (a corrupt file raises when a value is first read) is an
        error naming it, and makes an entity without components; so is a failure of the engine's
        own (a bug, logged with its traceback): the rest of the scene loads either way.
        """
        try:
            return self._components(prim, visible)
        except (Tf.ErrorException, UnicodeDecodeError) as error:
            path = str(prim.GetPath())
            self.problems.error(f"{path}: USD could not read its data ({usd_log.clean(safe_text(error))}); "
                                "it is drawn without it", path)
        except Exception as error:  # not the scene's fault: say so, keep the rest of the scene
            path = str(prim.GetPath())
            log.exception("internal error converting %s", path)
            self.problems.error(f"{path}: internal error ({type(error).__name__}: {safe_text(error)}); this is "
                                "a bug in Speculum, please report it with the scene; the prim is left out", path)
        self.problems.skip(str(prim.GetPath()), "its data could not be converted")
        return PrimResult()

    def _components(self, prim: Any, visible: bool | None) -> PrimResult:
        path = str(prim.GetPath())
        if visible is None:
            visible = UsdGeom.Imageable(prim).ComputeVisibility(self.time) != UsdGeom.Tokens.invisible
        result = PrimResult()
        is_camera = prim.IsA(UsdGeom.Camera)
        if prim.IsA(UsdGeom.Mesh) or primitives.is_primitive(prim):
            renderer = self.mesh_renderer(prim, visible)
            if renderer is not None:
                result.components.append(renderer)
                mesh_read = self.meshes.get(renderer.mesh)
                skin = self.skel.skin(prim, mesh_read) if mesh_read is not None else None  # UsdSkel: skel.py
                if skin is not None:
                    result.components.append(skin)
        elif is_camera:
            self.cameras.append(path)
            result.components.append(read_camera(prim, self.time, self.meters_per_unit, self.problems))
        elif prim.IsA(UsdGeom.PointInstancer):
            result.components.append(point_instances(self, prim, visible))
            result.prune = True
        elif prim.IsA(UsdLux.DistantLight):
            if visible:
                result.components.append(lights.distant_light(prim, self.time, self.problems))
            else:
                self.problems.skip(path, "invisible light")
        elif lights.is_dome(prim):
            environment = self.domes.environment(prim) if visible else None
            if environment is not None:
                result.components.append(environment)
            elif not visible:
                self.problems.skip(path, "invisible light")
        elif lights.is_local(prim):
            if visible:
                result.components.append(lights.local_light(prim, self.time, self.textures, self.problems))
            else:
                self.problems.skip(path, "invisible light")
        elif prim.HasAPI(UsdLux.LightAPI):
            lights.other_light(prim, self.problems)
            self.problems.skip(path, f"{prim.GetTypeName() or 'LightAPI'} light not supported")
        elif prim.IsA(UsdGeom.Gprim):
            self.unsupported_gprim(prim, "the entity has no mesh")
        effects, scripts = read_engine_data(prim, self.time, is_camera, self.problems, self.catalog)
        result.components.extend(effects)
        if scripts is not None:
            result.components.append(scripts)
        return result

    def unsupported_gprim(self, prim: Any, outcome: str) -> None:
        """One warning per gprim type that is not drawn (Points, BasisCurves, NurbsPatch...)."""
        path, type_name = str(prim.GetPath()), str(prim.GetTypeName())
        self.problems.once(
            ("gprim", type_name),
            f"{path}: {type_name} prims are not drawn yet (Mesh and the implicit surfaces are); "
            f"{outcome} (this is the first one)",
            path,
            f"{type_name} prims",
        )
        self.problems.skip(path, f"{type_name} not drawn")

    # -- meshes -------------------------------------------------------------------------------------

    def mesh_renderer(self, prim: Any, visible: bool) -> MeshRenderer | None:
        """The MeshRenderer of a Mesh or implicit-surface prim, reading its mesh once per key."""
        key = asset_key(prim)
        material, uv_set = self.material_of(prim)
        subsets = material_subsets(prim, self.time) if prim.IsA(UsdGeom.Mesh) else []
        read = self.read(prim, key, uv_set, subsets, self.color_request(material))
        if read is None:
            self.problems.skip(str(prim.GetPath()), "mesh not drawable")
            return None
        materials = None
        if read.data.groups is not None:
            materials = [self.subset_material(prim, subset) for subset, _ in subsets]
            if read.rest_group:
                materials.append(material)
        double_sided = bool(UsdGeom.Gprim(prim).GetDoubleSidedAttr().Get(self.time))
        return MeshRenderer(
            mesh=key, material=material, visible=visible, materials=materials, double_sided=double_sided
        )

    def read(self, prim: Any, key: str, uv_set: str | None, subsets: list[tuple[Any, np.ndarray]],
             colors: tuple[str | None, str | None] | None = None) -> MeshRead | None:
        """The mesh under `key`, converted the first time it is asked for; `colors`: the colour and
        opacity primvars to read per vertex (see color_request)."""
        if key in self.meshes:
            return self.meshes[key]
        source = prim.GetPrimInPrototype() if prim.IsInstanceProxy() else prim
        read: MeshRead | None
        if source.IsA(UsdGeom.Mesh):
            read = read_mesh(UsdGeom.Mesh(source), self.time, self.problems, uv_set, [f for _, f in subsets] or None,
                             colors, self.subdivision_level, self.refiners)
        else:
            data = primitives.tessellate(source, self.time, self.problems)
            read = MeshRead(data, "none", False) if len(data.indices) else None
            if read is None:
                path = str(prim.GetPath())
                self.problems.warn(f"{path}: {prim.GetTypeName()} of size zero; not drawn", path)
        self.meshes[key] = read
        if read is not None:
            self.world.meshes[key] = read.data
        return read

    # -- materials ----------------------------------------------------------------------------------

    def material_of(self, prim: Any) -> tuple[str, str | None]:
        """(material key, UV set its textures read or None) for gprim `prim`."""
        material = bound_material(prim)
        if material is not None:
            info = self.material_info(material)
            if info is not None:
                return asset_key(material.GetPrim()), info.uv_sets[0] if info.uv_sets else None
        else:
            found = self._check_binding(prim)
            if found is not None:
                return found
        from_color = display_color_material(prim, self.time, self.problems)
        if from_color is None:
            return DEFAULT_MATERIAL, None
        key, value = from_color
        self.world.materials[key] = value
        return key, None

    def color_request(self, key: str) -> tuple[str | None, str | None] | None:
        """(colour primvar, opacity primvar) the mesh must read per vertex for material `key` (a
        ``vertex_color`` material: a UsdPrimvarReader's primvars, or a gprim's displayColor and
        displayOpacity), or None."""
        material = self.world.materials.get(key)
        if material is None or not material.vertex_color:
            return None
        info = self.materials.get(key)
        if info is not None and (info.color_primvar or info.opacity_primvar):
            return info.color_primvar, info.opacity_primvar
        return "displayColor", "displayOpacity"

    def material_info(self, material: Any) -> MaterialInfo | None:
        """What UsdShade.Material `material` reads as, read once per key (see asset_key)."""
        key = asset_key(material.GetPrim())
        if key not in self.materials:
            info = self._read_material(material)
            self.materials[key] = info
            if info is not None:
                self.world.materials[key] = info.material
                if len(info.uv_sets) > 1:
                    self.problems.warn(
                        f"{key}: textures read several UV sets ({', '.join(info.uv_sets)}); only one per mesh is "
                        f"supported, using {info.uv_sets[0]}",
                        key,
                        "several UV sets",
                    )
        return self.materials[key]

    def _read_material(self, material: Any) -> MaterialInfo | None:
        """A UsdShade.Material read by what its surface is: a MaterialX network (outputs:mtlx:surface),
        else a UsdPreviewSurface, else an Omniverse MDL shader (OmniPBR, OmniGlass); otherwise
        read_material's warning and None."""
        mtlx = usd_surface_shader(material)
        if mtlx is not None:
            return self.mtlx.usd(material, mtlx)
        shader, _, _ = material.ComputeSurfaceSource(UsdShade.Tokens.universalRenderContext)
        if not (shader and shader.GetShaderId() == "UsdPreviewSurface"):
            mdl = mdl_surface_shader(material)
            if mdl is not None:
                return read_mdl(material, mdl, self.time, self.textures, self.problems)
        return read_material(material, self.time, self.textures, self.problems)

    def _check_binding(self, prim: Any) -> tuple[str, str | None] | None:
        """The material of a binding into a MaterialX document (.mtlx): usd-core cannot compose
        one, so the Material never exists and engine/scene/materialx.py reads the document itself
        (key: the binding target path). Else warn (once per target) that the binding names no
        Material, and None."""
        binding = UsdShade.MaterialBindingAPI(prim)
        _, relationship = binding.ComputeBoundMaterial(UsdShade.Tokens.preview)
        for target in (relationship or binding.GetDirectBindingRel()).GetTargets():
            if target.IsPropertyPath():  # the collection of a collection binding
                continue
            target_prim = self.stage.GetPrimAtPath(target)
            if target_prim and target_prim.IsA(UsdShade.Material):
                continue
            mtlx = referenced_document(self.stage, target)
            if mtlx is not None:
                key = str(target)
                if key not in self.materials:
                    info = self.mtlx.referenced(key, mtlx[0], mtlx[1], str(prim.GetPath()))
                    self.materials[key] = info
                    if info is not None:
                        self.world.materials[key] = info.material
                else:
                    self.mtlx.referenced(key, mtlx[0], mtlx[1], str(prim.GetPath()))  # records the binding
                info = self.materials[key]
                if info is not None:
                    return key, info.uv_sets[0] if info.uv_sets else None
            else:
                self.problems.once(
                    ("binding", str(target)),
                    f"{prim.GetPath()}.material:binding targets {target}, which is not a Material; using displayColor",
                    str(prim.GetPath()),
                    "missing material",
                )
        return None

    def subset_material(self, prim: Any, subset: Any) -> str:
        """Material key of one GeomSubset: its bound material, else the mesh's own."""
        material = bound_material(subset.GetPrim())
        if material is not None and self.material_info(material) is not None:
            return asset_key(material.GetPrim())
        if material is None:
            found = self._check_binding(subset.GetPrim())
            if found is not None:
                return found[0]
        return self.material_of(prim)[0]


def asset_key(prim: Any) -> str:
    """World.meshes / World.materials key of a gprim or material: its path, or for an instance proxy
    its path in its prototype, which every instance of the prototype shares."""
    if prim.IsInstanceProxy():
        return str(prim.GetPrimInPrototype().GetPath())
    return str(prim.GetPath())


def material_subsets(prim: Any, time: Any) -> list[tuple[Any, np.ndarray]]:
    """(UsdGeom.Subset, face indices) of the mesh's ``materialBind`` family of face subsets."""
    out = []
    for subset in UsdShade.MaterialBindingAPI(prim).GetMaterialBindSubsets():
        if subset.GetElementTypeAttr().Get(time) != UsdGeom.Tokens.face:
            continue
        indices = subset.GetIndicesAttr().Get(time)
        out.append((subset, np.asarray(indices if indices is not None else [], dtype=np.int64)))
    return out
