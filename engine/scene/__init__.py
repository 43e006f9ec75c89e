"""USD stage -> entities.

- load.py: :func:`load_scene` opens a file and walks the stage (transforms, entities, camera choice);
- convert.py: one prim -> its components, with the caches a load shares (reconcile calls it too);
- mesh.py, primitives.py, instancing.py: meshes, implicit surfaces, PointInstancers -> MeshData;
- material.py, textures.py: UsdPreviewSurface and UsdUVTexture -> Material, TextureRef, TextureData;
- lights.py, camera.py, engine_data.py: lights, cameras, ``engine:`` attributes -> components;
- xform.py: matrices between USD and the engine; problems.py, usd_log.py: warnings and USD's own
  diagnostics; report.py: what ``speculum check`` prints.

docs/usd.md says what is read and how to author engine data.
"""

from engine.scene.load import LoadedScene, SceneError, load_scene

__all__ = ["LoadedScene", "SceneError", "load_scene"]
