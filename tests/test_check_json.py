"""`speculum check --json` against its schema (docs/check.schema.json), several scenes and folders,
the summary table, and `speculum --version`."""

from __future__ import annotations

import json
from importlib.metadata import version
from pathlib import Path

import jsonschema
import pytest
from test_animation import write_animated
from test_cli import write_scene

from engine.cli import main

SCHEMA = json.loads((Path(__file__).resolve().parents[1] / "docs" / "check.schema.json").read_text())

BROKEN = """#usda 1.0
(
    metersPerUnit = 1
)

def Xform "A" (
    prepend references = @./missing.usda@
)
{
    double3 xformOp:translate = (1, 2, 3)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateX"]
}

def Cube "B"
{
    double size = -2
}
"""


def _check_json(capsys, *args: str) -> tuple[int, dict]:
    status = main(["check", "--json", *args])
    return status, json.loads(capsys.readouterr().out)


def test_a_report_matches_the_schema_and_counts_what_is_there(tmp_path: Path, capsys) -> None:
    status, report = _check_json(capsys, str(write_animated(tmp_path / "anim.usda")))
    jsonschema.validate(report, SCHEMA)
    assert status == 0 and report["exit_status"] == 0
    assert report["cameras"]["active"] == "/World/Camera" and not report["cameras"]["made"]
    assert report["animation"]["attributes"]["transform"] == 1 and report["animation"]["end"] == 48.0
    assert report["instancers"] == {"count": 1, "draws": 1, "instances": 2}
    assert report["distant_lights"] == 1


def test_problems_name_their_prim_and_attribute(tmp_path: Path, capsys) -> None:
    path = tmp_path / "broken.usda"
    path.write_text(BROKEN)
    status, report = _check_json(capsys, str(path))
    jsonschema.validate(report, SCHEMA)
    assert status == report["exit_status"] == 0  # broken, but it loads: warnings
    missing = [w for w in report["warnings"] if "missing.usda" in w["message"]]
    assert [(w["prim"], w["source"]) for w in missing] == [("/A", "usd")]
    size = [w for w in report["warnings"] if w["prim"] == "/B"]
    assert [(w["attribute"], w["source"]) for w in size] == [("size", "speculum")]


def test_several_scenes_and_a_folder_give_one_document_and_the_worst_status(tmp_path: Path, capsys) -> None:
    folder = tmp_path / "set"
    (folder / "sub").mkdir(parents=True)
    write_scene(folder / "a.usda")
    write_animated(folder / "sub" / "b.usda")
    (folder / "notes.txt").write_text("not a scene")
    missing = tmp_path / "gone.usda"
    status, document = _check_json(capsys, str(folder), str(missing))
    assert status == 2 and document["exit_status"] == 2
    assert document["schema"] == "speculum-check-many/1"
    scenes = document["scenes"]
    assert [Path(s["scene"]).name for s in scenes] == ["a.usda", "b.usda", "gone.usda"]
    for entry in scenes[:2]:
        jsonschema.validate(entry, SCHEMA)
    assert scenes[2]["exit_status"] == 2 and "gone.usda" in scenes[2]["error"]
    assert document["summary"]["scenes"] == 3 and document["summary"]["failed"] == 1


def test_several_scenes_as_text_end_with_a_summary_table(tmp_path: Path, capsys) -> None:
    a, b = write_scene(tmp_path / "a.usda"), write_animated(tmp_path / "b.usda")
    assert main(["check", str(a), str(b)]) == 0
    out = capsys.readouterr().out
    assert out.count("scene: ") == 2
    table = out.rsplit("\n\n", 1)[1].splitlines()
    assert table[0].split() == ["scene", "entities", "meshes", "triangles", "warnings", "errors", "status"]
    assert table[1].startswith(str(a)) and table[2].startswith(str(b))
    assert table[-1] == "2 scene(s), 0 with errors"


def test_an_empty_folder_is_an_error(tmp_path: Path, capsys) -> None:
    assert main(["check", str(tmp_path)]) == 2
    assert "holds no USD file" in capsys.readouterr().err


def test_version(capsys) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"speculum {version('speculum')}"
