"""The settings schema (engine/settings.py) and the one converter (engine/values.py): every value is
checked the same way wherever it enters -- USD, --set, the Python API, the frame -- and the
documentation is the schema's."""

from __future__ import annotations

import dataclasses
import logging
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf
from render_helpers import camera_world, render_world
from usd_helpers import new_stage

from engine import values
from engine.cli import main
from engine.components import SSAO, SSR, Lighting, Shadows, Tonemap
from engine.render.renderer import Renderer
from engine.scene import load_scene
from engine.session import SessionError, apply_camera_overrides
from engine.settings import SettingError, default_catalog, fields, rule_text
from engine.world import World

REPO = Path(__file__).resolve().parents[1]

# -- the converter --------------------------------------------------------------------------------


def test_text_and_usd_values_convert_by_kind() -> None:
    assert values.parse_text("1.5", "float") == 1.5 and values.parse_text(" 3 ", "int") == 3
    assert values.parse_text("off", "bool") is False and values.parse_text("Yes", "bool") is True
    assert values.parse_text("0.1,0.2,0.3", "float3") == (0.1, 0.2, 0.3)
    assert values.convert(Gf.Vec3f(1, 2, 3), "float3") == (1.0, 2.0, 3.0)
    assert values.convert(2, "float") == 2.0 and isinstance(values.convert(2, "float"), float)
    for value, kind in ((3.0, "int"), (True, "int"), (1, "bool"), ("1", "float"), ((1, 2), "float3")):
        with pytest.raises(values.ConversionError, match="expected"):
            values.convert(value, kind)
    for text, kind in (("nan", "float"), ("inf", "float"), ("1,nan,2", "float3"), ("maybe", "bool"), ("2.5", "int")):
        with pytest.raises(values.ConversionError):
            values.parse_text(text, kind)


# -- the schema -----------------------------------------------------------------------------------


def test_every_field_of_every_type_declares_a_valid_default() -> None:
    catalog = default_catalog()
    for cls in catalog:
        settings = cls()
        assert catalog.problems(settings) == [], cls
        for f in fields(cls):
            assert f.spec.doc, f.label
            assert f.default == getattr(settings, f.name)


def test_compile_time_fields_become_defines() -> None:
    from engine.settings import defines

    assert defines(SSR(mode="stochastic", rays=8)) == {
        "MODE_MIP": 0, "MODE_STOCHASTIC": 1, "MODE": "MODE_STOCHASTIC",
        "TRACER_DDA": 0, "TRACER_HIZ": 1, "TRACER": "TRACER_HIZ", "HALF_RES": True,
        "MAX_STEPS": 48, "REFINE_STEPS": 4, "RAYS": 8,
    }
    assert defines(Shadows(cascades=2, filter_size=5)) == {"SHADOW_CASCADES": 2, "FILTER_SIZE": 5}


def test_the_rules_read_as_the_docs_say() -> None:
    rule = {f.label: rule_text(f) for cls in default_catalog() for f in fields(cls)}
    assert rule["SSAO.radius"] == "in (0, 100]"
    assert rule["SSAO.bias"] == "in [0, radius)"
    assert rule["Shadows.max_distance"] == "> 0"
    assert rule["Lighting.ambient_color"] == "each in [0, 1]"
    assert rule["IBL.specular_size"] == "a power of two in [4, 2048]"
    assert rule["Tonemap.curve"] == "one of aces, agx, linear"


def test_the_python_api_validates_on_construction() -> None:
    with pytest.raises(SettingError, match=r"SSAO.samples must be in \[1, 4096\] \(count\); got 0"):
        SSAO(samples=0)
    with pytest.raises(SettingError, match=r"SSAO.bias must be in \[0, radius\) = \[0, 0.01\) \(m\); got 0.02"):
        SSAO(radius=0.01)
    with pytest.raises(SettingError, match="Lighting.ambient: expected a finite number, got nan"):
        Lighting(ambient=math.nan)
    assert SSAO(radius=0.01, bias=0.005).radius == 0.01


def test_docs_settings_md_is_generated_from_the_schema() -> None:
    result = subprocess.run([sys.executable, str(REPO / "tools" / "make_settings_doc.py"), "--check"],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    text = (REPO / "docs" / "settings.md").read_text()
    assert "| `samples` | int | 16 | in [1, 4096] | count | `SAMPLES` |" in text
    assert "| `enabled` | bool | true |" in text


# -- USD -------------------------------------------------------------------------------------------


def camera_scene(tmp_path: Path, **attributes: tuple[object, object]) -> Path:
    stage, path = new_stage(tmp_path)
    from pxr import UsdGeom

    prim = UsdGeom.Camera.Define(stage, "/Cam").GetPrim()
    for name, (sdf_type, value) in attributes.items():
        prim.CreateAttribute(name.replace("__", ":"), sdf_type).Set(value)
    stage.GetRootLayer().Save()
    return path


def load(path: Path) -> tuple[World, list[str]]:
    world = World(path.stem)
    loaded = load_scene(path, world)
    return world, loaded.warnings


def test_usd_values_out_of_range_warn_with_the_range_and_keep_the_default(tmp_path: Path) -> None:
    path = camera_scene(
        tmp_path,
        engine__ssao__samples=(Sdf.ValueTypeNames.Int, 0),
        engine__shadows__depth_bias=(Sdf.ValueTypeNames.Float, -50.0),
        engine__lighting__ambient=(Sdf.ValueTypeNames.Float, float("nan")),
        engine__ssr__stride=(Sdf.ValueTypeNames.Float, 8.0),
    )
    world, warnings = load(path)
    try:
        camera = world.entity("/Cam")
        assert world.component(camera, SSAO).samples == 16
        assert world.component(camera, Shadows).depth_bias == 0.5
        assert world.component(camera, Lighting).ambient == 0.25
        assert world.component(camera, SSR).stride == 8.0  # the valid one is kept
        settings_warnings = [w for w in warnings if "engine:" in w]
        assert len(settings_warnings) == 3, warnings
        samples = next(w for w in settings_warnings if "engine:ssao:samples" in w)
        assert samples.startswith("/Cam.engine:ssao:samples = 0: SSAO.samples must be in [1, 4096] (count)")
        assert "the default 16 is used" in samples
        assert any("Shadows.depth_bias must be in [0, 10] (texels); got -50" in w for w in settings_warnings)
        assert any("engine:lighting:ambient = nan: is not finite (Lighting.ambient" in w for w in settings_warnings)
    finally:
        world.close()


def test_a_rule_across_fields_blames_the_authored_value(tmp_path: Path) -> None:
    alone = camera_scene(tmp_path / "a", engine__ssao__radius=(Sdf.ValueTypeNames.Float, 0.01))
    world, warnings = load(alone)
    try:
        ssao = world.component(world.entity("/Cam"), SSAO)
        assert (ssao.radius, ssao.bias) == (0.5, 0.02)
        [warning] = [w for w in warnings if "engine:ssao" in w]
        assert "engine:ssao:radius = 0.01" in warning and "makes SSAO.bias must be in [0, radius)" in warning
    finally:
        world.close()
    both = camera_scene(tmp_path / "b", engine__ssao__radius=(Sdf.ValueTypeNames.Float, 0.01),
                        engine__ssao__bias=(Sdf.ValueTypeNames.Float, 0.005))
    world, warnings = load(both)
    try:
        ssao = world.component(world.entity("/Cam"), SSAO)
        assert ssao.radius == pytest.approx(0.01) and ssao.bias == pytest.approx(0.005)
        assert not [w for w in warnings if "engine:ssao" in w]
    finally:
        world.close()


def test_check_counts_a_bad_setting_and_render_uses_the_default(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    path = camera_scene(tmp_path, engine__ssao__samples=(Sdf.ValueTypeNames.Int, 0))
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "engine:ssao:samples = 0: SSAO.samples must be in [1, 4096]" in out
    assert main(["render", str(path), "--size", "16x16", "-o", str(tmp_path / "out.png")]) == 0


# -- --set -----------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("shadows.depth_bias=-50", r"--set shadows.depth_bias=-50: Shadows.depth_bias must be in \[0, 10\] \(texels\)"),
        ("lighting.ambient=-3", r"Lighting.ambient must be in \[0, 100\]; got -3"),
        ("tonemap.exposure=nan", "Tonemap.exposure: expected a float, got 'nan'"),
        ("ssao.samples=many", "SSAO.samples: expected an int"),
        ("ssao.radius=0.01", r"SSAO.bias must be in \[0, radius\)"),
        ("lighting.view=fancy", "Lighting.view must be one of all, lit, none"),
        ("ssr.nothing=1", "unknown setting ssr.nothing; valid ones: auto_exposure.high_percent"),
    ],
)
def test_set_rejects_values_out_of_their_rule_before_rendering(
    tmp_path: Path, capsys: pytest.CaptureFixture, override: str, message: str
) -> None:
    path = camera_scene(tmp_path)
    assert main(["render", str(path), "--set", override, "-o", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert __import__("re").search(message, err), err
    assert not (tmp_path / "x.png").exists()


def test_a_rejected_override_leaves_the_camera_as_it_was(tmp_path: Path) -> None:
    world, _ = load(camera_scene(tmp_path))
    try:
        camera = world.entity("/Cam")
        with pytest.raises(SessionError):
            apply_camera_overrides(world, ["ssao.samples=8", "ssao.radius=-1"])
        assert world.component(camera, SSAO).samples == 16
        apply_camera_overrides(world, ["ssao.samples=8", "ssr.enabled=off"])
        assert world.component(camera, SSAO).samples == 8 and not world.component(camera, SSR).enabled
    finally:
        world.close()


# -- enabled, and the frame ------------------------------------------------------------------------


def test_enabled_false_is_the_effect_removed(gl_ctx, shaders, tmp_path: Path) -> None:
    """--set ssr.enabled=false, engine:ssr:enabled = false and removing the component draw the same."""
    renderer = Renderer(gl_ctx, (32, 32), shaders)
    try:
        images = []
        for settings in ([SSR(enabled=False)], []):
            world = camera_world((0, 1, 3), (0, 0, 0), Lighting(), Tonemap(), *settings)
            from engine import geometry
            from engine.components import MeshRenderer

            world.meshes["ball"] = geometry.uv_sphere()
            world.spawn("/ball", MeshRenderer("ball"))
            system = render_world(renderer, world)
            assert system.last_frame is not None and system.last_frame.get(SSR) is None
            system.process(world, 0.0)
            images.append(renderer.read_hdr())
        np.testing.assert_array_equal(images[0], images[1])
    finally:
        renderer.release()
    path = camera_scene(tmp_path, engine__ssr__enabled=(Sdf.ValueTypeNames.Bool, False))
    world, _ = load(path)
    try:
        assert not world.component(world.entity("/Cam"), SSR).enabled
    finally:
        world.close()


def test_a_value_a_script_breaks_is_drawn_at_its_default_with_one_warning(
    gl_ctx, shaders, caplog: pytest.LogCaptureFixture
) -> None:
    renderer = Renderer(gl_ctx, (16, 16), shaders)
    try:
        ssao = SSAO()
        world = camera_world((0, 1, 3), (0, 0, 0), Lighting(), ssao)
        ssao.samples = 0  # as a script might
        with caplog.at_level(logging.WARNING, logger="engine.systems.render"):
            system = render_world(renderer, world)
            system.process(world, 0.0)
        frame = system.last_frame
        assert frame is not None
        drawn = frame.get(SSAO)
        assert drawn is not None and drawn.samples == 16 and drawn is not ssao and ssao.samples == 0
        for f in dataclasses.fields(ssao):
            assert f.name == "samples" or getattr(drawn, f.name) == getattr(ssao, f.name), f.name
        found = [r.getMessage() for r in caplog.records if "SSAO.samples" in r.getMessage()]
        assert len(found) == 1 and "/camera" in found[0] and "drawn with the default" in found[0]
    finally:
        renderer.release()
