"""Typed script parameters: values as usd-core returns them reach the instance typed; wrong types
and unknown names warn (naming prim and attribute) and leave the default."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest
from plugin_helpers import loader_makes_script_specs, write_scene_script, write_usda
from pxr import Gf, Sdf, Usd, UsdGeom
from pyglm import glm

from engine.app import App
from engine.components import ScriptSpec
from engine.scripts import attach_scene_scripts
from engine.scripts.params import Param, ParamError, static_params
from engine.world import World

TYPED = '''
    from pathlib import Path

    from pyglm import glm

    from engine import Script


    class Typed(Script):
        speed: float = 1.0
        count: int = 1
        flag: bool = False
        label: str = "none"
        axis: glm.vec3 = glm.vec3(0, 1, 0)
        uv: glm.vec2 = glm.vec2(0, 0)
        tint: glm.vec4 = glm.vec4(1, 1, 1, 1)
        cells: glm.ivec3 = glm.ivec3(1, 1, 1)
        texture: Path = Path("none.png")
        maybe: float | None = None
'''


@pytest.fixture(autouse=True)
def _private_config(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SPECULUM_CONFIG_DIR", str(tmp_path / "config"))


def _stage_values(tmp_path: Path, attributes: dict[str, tuple[object, object]]) -> tuple[Path, dict]:
    """A real stage with attributes engine:Typed:<name> of the given (Sdf type, value); returns the
    scene file and {name: (attribute name, value as Attribute.Get() gives it)} (the loader's form)."""
    scene = tmp_path / "scene" / "typed.usda"
    scene.parent.mkdir(parents=True, exist_ok=True)
    (scene.parent / "tex.png").write_bytes(b"not really a png")
    stage = Usd.Stage.CreateNew(str(scene))
    prim = UsdGeom.Xform.Define(stage, "/World/Thing").GetPrim()
    for name, (sdf_type, value) in attributes.items():
        prim.CreateAttribute(f"engine:Typed:{name}", sdf_type, custom=True).Set(value)
    stage.GetRootLayer().Save()
    reopened = Usd.Stage.Open(str(scene))
    thing = reopened.GetPrimAtPath("/World/Thing")
    params = {}
    for name in attributes:
        attr = thing.GetAttribute(f"engine:Typed:{name}")
        params[name] = (str(attr.GetName()), attr.Get())
    return scene, params


def _attach_typed(tmp_path: Path, attributes: dict[str, tuple[object, object]]):
    scene, params = _stage_values(tmp_path, attributes)
    write_scene_script(scene.parent, "Typed", TYPED)
    world = World()
    world.spawn("/World/Thing", ScriptSpec(ids=["Typed"], params={"Typed": params}))
    report = attach_scene_scripts(world, scene, trust=True)
    return world, report


def test_every_kind_from_usd_reaches_the_instance(tmp_path: Path) -> None:
    world, report = _attach_typed(
        tmp_path,
        {
            "speed": (Sdf.ValueTypeNames.Float, 2.5),
            "count": (Sdf.ValueTypeNames.Int, 7),
            "flag": (Sdf.ValueTypeNames.Bool, True),
            "label": (Sdf.ValueTypeNames.Token, "hello"),
            "axis": (Sdf.ValueTypeNames.Float3, Gf.Vec3f(1, 2, 3)),
            "uv": (Sdf.ValueTypeNames.Double2, Gf.Vec2d(0.5, 0.25)),
            "tint": (Sdf.ValueTypeNames.Color4f, Gf.Vec4f(0.1, 0.2, 0.3, 1.0)),
            "cells": (Sdf.ValueTypeNames.Int3, Gf.Vec3i(4, 5, 6)),
            "texture": (Sdf.ValueTypeNames.Asset, Sdf.AssetPath("./tex.png")),
            "maybe": (Sdf.ValueTypeNames.Double, 4.0),
        },
    )
    assert report.errors == [] and report.warnings == []
    (script,) = report.instances
    assert script.speed == 2.5 and type(script.speed) is float
    assert script.count == 7 and type(script.count) is int
    assert script.flag is True
    assert script.label == "hello"
    assert isinstance(script.axis, glm.vec3) and script.axis == glm.vec3(1, 2, 3)
    assert isinstance(script.uv, glm.vec2) and script.uv == glm.vec2(0.5, 0.25)
    assert isinstance(script.tint, glm.vec4) and script.tint.y == pytest.approx(0.2)
    assert isinstance(script.cells, glm.ivec3) and script.cells == glm.ivec3(4, 5, 6)
    assert isinstance(script.texture, Path)
    assert script.texture == (tmp_path / "scene" / "tex.png").resolve()  # USD resolved it
    assert script.maybe == 4.0
    uses = {p.name: p for p in report.uses[0].params}
    assert uses["speed"].attribute == "engine:Typed:speed" and uses["maybe"].attribute is not None
    world.close()


def test_an_int_widens_to_float_and_an_unresolved_asset_is_anchored_at_the_scene_folder(tmp_path: Path) -> None:
    world, report = _attach_typed(
        tmp_path,
        {
            "speed": (Sdf.ValueTypeNames.Int, 3),
            "texture": (Sdf.ValueTypeNames.Asset, Sdf.AssetPath("textures/missing.png")),
            "label": (Sdf.ValueTypeNames.String, "a string"),
        },
    )
    (script,) = report.instances
    assert script.speed == 3.0 and type(script.speed) is float
    assert script.texture == (tmp_path / "scene").resolve() / "textures" / "missing.png"
    assert script.label == "a string"
    world.close()


def test_wrong_types_warn_naming_prim_and_attribute_and_keep_the_default(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    with caplog.at_level(logging.WARNING):
        world, report = _attach_typed(
            tmp_path,
            {
                "speed": (Sdf.ValueTypeNames.String, "fast"),
                "count": (Sdf.ValueTypeNames.Float, 2.5),
                "flag": (Sdf.ValueTypeNames.Int, 1),
                "axis": (Sdf.ValueTypeNames.Float2, Gf.Vec2f(1, 2)),
                "cells": (Sdf.ValueTypeNames.Float3, Gf.Vec3f(1.5, 2, 3)),
                "texture": (Sdf.ValueTypeNames.Float, 1.0),
                "label": (Sdf.ValueTypeNames.Bool, True),
                "bogus": (Sdf.ValueTypeNames.Float, 1.0),
            },
        )
    (script,) = report.instances
    assert (script.speed, script.count, script.flag, script.label) == (1.0, 1, False, "none")
    assert script.axis == glm.vec3(0, 1, 0) and script.cells == glm.ivec3(1, 1, 1)
    assert script.texture == Path("none.png")
    assert len(report.warnings) == 8
    for name in ("speed", "count", "flag", "axis", "cells", "texture", "label", "bogus"):
        (message,) = [w for w in report.warnings if f"engine:Typed:{name}" in w]
        assert message.startswith("/World/Thing: ")
    speed = next(w for w in report.warnings if "engine:Typed:speed" in w)
    assert "'fast'" in speed and "float" in speed and "default 1" in speed
    assert "no parameter 'bogus'" in next(w for w in report.warnings if "bogus" in w)
    logged = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert all(w in logged for w in report.warnings)
    world.close()


def test_parameters_for_a_script_the_prim_does_not_name_warn(tmp_path: Path) -> None:
    world = World()
    world.spawn(
        "/World/A",
        ScriptSpec(
            ids=["Rotator"],
            params={
                "Rotator": {"speed": ("engine:Rotator:speed", 10.0)},
                "Orbit": {"distance": ("engine:Orbit:distance", 2.0)},
            },
        ),
    )
    report = attach_scene_scripts(world, None)
    assert report.instances[0].speed == 10.0
    (warning,) = report.warnings
    assert warning.startswith("/World/A: engine:Orbit:distance:") and "does not name 'Orbit'" in warning
    world.close()


def test_coerce_directly() -> None:
    p = Param("axis", "vec3", glm.vec3(0), "glm.vec3", vector=glm.vec3)
    assert p.coerce((1, 2, 3)) == glm.vec3(1, 2, 3)
    assert p.coerce([0.5, 0.5, 0.5]) == glm.vec3(0.5)
    for bad in ("abc", (1, 2), (1, "2", 3), (True, 0, 0), (float("nan"), 0, 0), 3.0):
        with pytest.raises(ParamError):
            p.coerce(bad)
    other = Param("log", "other", None, "list[str] | None")
    with pytest.raises(ParamError, match="cannot be set from USD"):
        other.coerce(["x"])


def test_static_params_read_without_running() -> None:
    name, params = static_params(
        "import os\nos.system('echo never')\n"
        "class Spin(Script):\n"
        "    speed: float = 2.0\n    axis: glm.vec3 = glm.vec3(0, 1, 0)\n    _private: int = 1\n"
        "    label: str | None = None\n"
    )
    assert name == "Spin"
    assert list(params) == ["speed", "axis", "label"]
    assert params["speed"].default == 2.0 and params["axis"].kind == "vec3"
    assert params["axis"].describe() == "axis: vec3 = glm.vec3(0, 1, 0)"
    assert params["label"].kind == "string" and params["label"].optional


@pytest.fixture
def loader_ready(tmp_path: Path) -> None:
    """The loader turns engine:scripts into ScriptSpec (issue 3 landed: a failure, not a skip)."""
    assert loader_makes_script_specs(tmp_path), "engine/scene no longer fills ScriptSpec from engine:scripts"


def test_typed_parameters_from_a_usda_file_end_to_end(tmp_path: Path, loader_ready: None) -> None:
    from engine.scene.load import load_scene

    scene = write_usda(
        tmp_path / "e2e" / "scene.usda",
        {
            "Spinner": [
                'custom string[] engine:scripts = ["Rotator", "Typed"]',
                "custom float engine:Rotator:speed = 2",
                "custom float3 engine:Rotator:axis = (0, 0, 1)",
                "custom int engine:Typed:count = 4",
                "custom bool engine:Typed:flag = true",
                'custom string engine:Typed:label = "from usda"',
                "custom double2 engine:Typed:uv = (0.5, 1)",
                "custom asset engine:Typed:texture = @./tex.png@",
                'custom string engine:Typed:speed = "wrong"',
            ],
            "Blender": [
                'custom string[] userProperties:engine:scripts = ["Rotator"]',
                "custom float userProperties:engine:Rotator:speed = 7",
            ],
        },
    )
    (scene.parent / "tex.png").write_bytes(b"x")
    write_scene_script(scene.parent, "Typed", TYPED)
    app = App()
    load_scene(scene, app.world)
    report = attach_scene_scripts(app.world, scene, trust=True)
    assert report.errors == []
    by_prim = {(u.prim, u.id): u.instance for u in report.uses}
    rotator = by_prim[("/World/Spinner", "Rotator")]
    typed = by_prim[("/World/Spinner", "Typed")]
    assert rotator.speed == 2.0 and rotator.axis == glm.vec3(0, 0, 1)
    assert (typed.count, typed.flag, typed.label, typed.uv) == (4, True, "from usda", glm.vec2(0.5, 1))
    assert typed.texture == (scene.parent / "tex.png").resolve()
    (warning,) = report.warnings
    assert warning.startswith("/World/Spinner: engine:Typed:speed = 'wrong'") and typed.speed == 1.0
    assert by_prim[("/World/Blender", "Rotator")].speed == 7.0
    app.step(0.5)
    app.close()
