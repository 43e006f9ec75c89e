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
  GPU uploads it once. Implicit prims of equal shapes (type, axis and dimensions: everything their
  tessellation reads, primitives.shape) that a load converts share one key,
  ``primitives.shape_name`` (``Cube(size=1.0)``), and one MeshData; a shape only one prim has
  keeps the prim's path. The material key is the bound material's path (the same rule for a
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
from pxr import Tf, Usd, UsdGeom, UsdLux, UsdShade, UsdSkel

from engine.components.render import DEFAULT_MATERIAL, MeshData, MeshRenderer, PointInstances
from engine.scene import lights, primitives, usd_log
from engine.scene.camera import honour_camera_exposure, read_camera
from engine.scene.engine_data import engine_properties, read_engine_data
from engine.scene.instancing import point_instances
from engine.scene.material import MaterialInfo, bound_material, bound_materials, display_color_material, read_material
from engine.scene.materialx import MaterialXReader, referenced_document, usd_surface_shader
from engine.scene.mdl import mdl_surface_shader, read_mdl
from engine.scene.mesh import MeshRead, Polygons, plain_polygons, read_mesh, read_polygons
from engine.scene.primitives import Shape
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
        #: Set by the load's walk (engine/scene/load.py) around the walk, which then calls flush():
        #: plain polygon meshes wait to be read together (mesh.read_polygons), implicit prims of one
        #: shape are moved onto one key, and material bindings are computed for all gprims at once.
        self.batch = False
        self._pending: list[tuple[str, MeshRead, Polygons]] = []
        self._waiting = _waiting()  # what a waiting mesh holds until flush()
        #: shape -> (what it reads as, the mesh keys of the prims having it, whether that is one
        #: shared key) of the implicit surfaces converted
        self._shapes: dict[Shape, tuple[MeshRead | None, list[str], bool]] = {}
        #: the key of an implicit prim (its path) -> the mesh key it got
        self._implicit_keys: dict[str, str] = {}
        #: type name -> its schema's doubleSided fallback
        self._double_sided: dict[str, bool] = {}
        #: prim path -> bound material (None: none) of every gprim and subset, when batching
        self._bindings: dict[str, Any] | None = None

    # -- dispatch -----------------------------------------------------------------------------------

    def components(self, prim: Any, visible: bool | None = None, names: list[str] | None = None) -> PrimResult:
        """The components of `prim`'s entity (its Prim and Transform are the caller's).

        `visible`: the prim's inherited visibility when the caller tracks it, else it is computed.
        `names`: the prim's authored property names when the caller has them (read otherwise).
        A prim whose data USD cannot read (a corrupt file raises when a value is first read) is an
        error naming it, and makes an entity without components; so is a failure of the engine's
        own (a bug, logged with its traceback): the rest of the scene loads either way.
        """
        try:
            return self._components(prim, visible, names)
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

    def _components(self, prim: Any, visible: bool | None, names: list[str] | None) -> PrimResult:
        path = str(prim.GetPath())
        if names is None:
            names = prim.GetAuthoredPropertyNames()
        if visible is None:
            visible = UsdGeom.Imageable(prim).ComputeVisibility(self.time) != UsdGeom.Tokens.invisible
        result = PrimResult()
        is_camera = prim.IsA(UsdGeom.Camera)
        if prim.IsA(UsdGeom.Mesh) or primitives.is_primitive(prim):
            renderer = self.mesh_renderer(prim, visible, names)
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
        effects, scripts = read_engine_data(prim, self.time, is_camera, self.problems, self.catalog, names)
        if is_camera:
            honour_camera_exposure(result.components[0], effects, engine_properties(prim, names))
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

    def mesh_renderer(self, prim: Any, visible: bool, names: list[str] | None = None) -> MeshRenderer | None:
        """The MeshRenderer of a Mesh or implicit-surface prim, reading its mesh once per key.
        `names`: the prim's authored property names, when the caller has them."""
        key = asset_key(prim)
        material, uv_set = self.material_of(prim)
        read: MeshRead | None
        if prim.IsA(UsdGeom.Mesh):
            subsets = material_subsets(prim, self.time)
            read = self.read(prim, key, uv_set, subsets, self.color_request(material), names)
        else:
            subsets = []
            key, read = self.implicit(prim, key)
        if read is None:
            self.problems.skip(str(prim.GetPath()), "mesh not drawable")
            return None
        materials = None
        if read.data.groups is not None:
            materials = [self.subset_material(prim, subset) for subset, _ in subsets]
            if read.rest_group:
                materials.append(material)
        if names is None or "doubleSided" in names:
            double_sided = bool(UsdGeom.Gprim(prim).GetDoubleSidedAttr().Get(self.time))
        else:  # unauthored: the schema's fallback (Plane's is true), once per type
            type_name = str(prim.GetTypeName())
            if type_name not in self._double_sided:
                fallback = prim.GetPrimDefinition().GetAttributeFallbackValue("doubleSided")
                self._double_sided[type_name] = bool(fallback)
            double_sided = self._double_sided[type_name]
        return MeshRenderer(
            mesh=key, material=material, visible=visible, materials=materials, double_sided=double_sided
        )

    def read(self, prim: Any, key: str, uv_set: str | None, subsets: list[tuple[Any, np.ndarray]],
             colors: tuple[str | None, str | None] | None = None, names: list[str] | None = None) -> MeshRead | None:
        """The mesh under `key`, converted the first time it is asked for; `colors`: the colour and
        opacity primvars to read per vertex (see color_request). When batching, a plain polygon
        mesh (mesh.plain_polygons) is read by flush(), with all the others: until then its MeshRead
        holds an empty MeshData."""
        if key in self.meshes:
            return self.meshes[key]
        source = prim.GetPrimInPrototype() if prim.IsInstanceProxy() else prim
        read: MeshRead | None
        if source.IsA(UsdGeom.Mesh):
            if self.batch and not subsets and colors is None and not prim.HasAPI(UsdSkel.BindingAPI):
                if names is None or source != prim:
                    names = source.GetAuthoredPropertyNames()
                cage = self.subdivision_level == 0 or (self.subdivision_level is None and self.refiners.level_cap == 0)
                polygons = plain_polygons(UsdGeom.Mesh(source), self.time, self.problems, names, uv_set, cage)
                if polygons is not None:
                    scheme = str(UsdGeom.Mesh(source).GetSubdivisionSchemeAttr().Get(self.time)) if cage else "none"
                    read = MeshRead(self._waiting, scheme, False)
                    self._pending.append((key, read, polygons))
                    self.meshes[key] = read
                    self.world.meshes[key] = read.data  # a place in the order; flush() fills it
                    return read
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

    def implicit(self, prim: Any, key: str) -> tuple[str, MeshRead | None]:
        """(mesh key, what was read) of an implicit-surface prim whose own key is `key`: its shape
        is read (with its warnings) once per key and tessellated once per shape. A shape a load
        already shares (``primitives.shape_name`` in World.meshes, as after a load) is that key;
        otherwise `key`, which flush() moves onto the shared key when other prims have the shape."""
        if key in self._implicit_keys:
            final = self._implicit_keys[key]
            return final, self.meshes.get(final)
        source = prim.GetPrimInPrototype() if prim.IsInstanceProxy() else prim
        of = primitives.shape(source, self.time, self.problems)
        known = self._shapes.get(of)
        if known is None:
            shared = primitives.shape_name(of)
            existing = self.world.meshes.get(shared)
            if existing is not None:  # shared by the load: this converter is a reload's
                known = (MeshRead(existing, "none", False), [shared], True)
                self.meshes[shared] = known[0]
            else:
                data = primitives.build(of)
                known = (MeshRead(data, "none", False) if len(data.indices) else None, [], False)
            self._shapes[of] = known
        read, keys, shared_before = known
        if read is None:
            path = str(prim.GetPath())
            self.problems.warn(f"{path}: {prim.GetTypeName()} of size zero; not drawn", path)
            self.meshes[key] = None
            self._implicit_keys[key] = key
            return key, None
        if shared_before:
            final = keys[0]
        else:
            final = key
            keys.append(key)
            self.meshes[key] = read
            self.world.meshes[key] = read.data
        self._implicit_keys[key] = final
        return final, read

    def flush(self) -> dict[str, str]:
        """Finish what batching deferred: read the waiting polygon meshes in one pass, and move the
        implicit prims of a shape several have onto its shared key. Returns {old key: new key}
        for the MeshRenderers and InstanceBatches made meanwhile (rename_meshes applies it)."""
        if self._pending:
            pending, self._pending = self._pending, []
            for (key, waiting, _), data in zip(pending, read_polygons([p for _, _, p in pending]), strict=True):
                waiting.data = data
                self.world.meshes[key] = data
        self._bindings = None  # the walk is over: later prims (a reload's) ask one by one
        renames: dict[str, str] = {}
        for of, (read, keys, shared_before) in list(self._shapes.items()):
            if read is None or len(keys) < 2 or shared_before:
                continue
            shared = primitives.shape_name(of)
            for key in keys:
                renames[key] = shared
                self._implicit_keys[key] = shared
                del self.meshes[key]
                self.world.meshes.pop(key, None)
            self._shapes[of] = (read, [shared], True)
            self.meshes[shared] = read
            self.world.meshes[shared] = read.data
        return renames

    # -- materials ----------------------------------------------------------------------------------

    def material_of(self, prim: Any) -> tuple[str, str | None]:
        """(material key, UV set its textures read or None) for gprim `prim`."""
        material = self.bound_material(prim)
        if material is not None:
            key = asset_key(material.GetPrim())
            info = self.material_info(material, key)
            if info is not None:
                return key, info.uv_sets[0] if info.uv_sets else None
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

    def bound_material(self, prim: Any) -> Any:
        """material.bound_material of `prim`; when batching, computed for every gprim and subset of
        the stage in one UsdShade call the first time (its binding caches shared), then looked up."""
        if not self.batch:
            return bound_material(prim)
        if self._bindings is None:
            predicate = Usd.TraverseInstanceProxies(Usd.PrimIsDefined & ~Usd.PrimIsAbstract)
            prims = [p for p in Usd.PrimRange.Stage(self.stage, predicate)
                     if p.IsA(UsdGeom.Gprim) or p.IsA(UsdGeom.Subset)]
            self._bindings = dict(zip((str(p.GetPath()) for p in prims), bound_materials(prims), strict=True))
        found = self._bindings.get(str(prim.GetPath()), _UNKNOWN)
        return bound_material(prim) if found is _UNKNOWN else found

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

    def material_info(self, material: Any, key: str | None = None) -> MaterialInfo | None:
        """What UsdShade.Material `material` reads as, read once per key (see asset_key; `key`:
        its key, when the caller has it)."""
        if key is None:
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
        material = self.bound_material(subset.GetPrim())
        if material is not None and self.material_info(material) is not None:
            return asset_key(material.GetPrim())
        if material is None:
            found = self._check_binding(subset.GetPrim())
            if found is not None:
                return found[0]
        return self.material_of(prim)[0]


_UNKNOWN: Any = object()


def _waiting() -> MeshData:
    """The empty MeshData a mesh waiting for Converter.flush holds."""
    empty = np.zeros((0, 3), np.float32)
    return MeshData(positions=empty, normals=empty, indices=np.zeros((0, 3), np.uint32))


def rename_meshes(components: list[Any], renames: dict[str, str]) -> None:
    """Point the MeshRenderers and InstanceBatches among `components` at their meshes' new keys
    (Converter.flush's `renames`)."""
    for component in components:
        if isinstance(component, MeshRenderer):
            component.mesh = renames.get(component.mesh, component.mesh)
        elif isinstance(component, PointInstances):
            for batch in component.batches:
                batch.mesh = renames.get(batch.mesh, batch.mesh)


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
