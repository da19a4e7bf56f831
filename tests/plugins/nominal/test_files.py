"""Nominal files and tracker_from_part files: good ones load, bad ones get one line."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from gluekit_plugins.nominal._files import load_layout, load_tracker_from_part
from gluekit_plugins.nominal.layout import NominalParams
from pydantic import ValidationError

HEADER = "seam,x,y,z"


def _csv(tmp_path: Path, text: str, name: str = "design.csv") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _rows(sid: str, y: float, n: int = 3, length: float = 200.0) -> str:
    return "".join(f"{sid},{x:g},{y:g},0\n" for x in np.linspace(0.0, length, n))


def _error(path: Path) -> str:
    with pytest.raises(ValueError) as info:
        load_layout(path)
    text = str(info.value)
    assert "\n" not in text and str(path) in text
    return text


def test_csv_positions_and_normals_load(tmp_path: Path) -> None:
    body = HEADER + ",skin_nx,skin_ny,skin_nz,wall_nx,wall_ny,wall_nz\n"
    body += "a,0,0,0,0,0,1.02,0,-1,0\na,0,0,0,0,0,1,0,-1,0\na,100,0,0,0,0,1,0,-1,0\n"
    body += "b,0,30,0,0,0,1,0,1,0\nb,100,30.5,0,0,0,1,0,1,0\n"
    lay = load_layout(_csv(tmp_path, body))
    assert [s.id for s in lay.seams] == ["a", "b"] and lay.has_normals
    assert len(lay.seams[0].points) == 2  # the repeated first point is dropped
    assert np.allclose(np.linalg.norm(lay.seams[0].skin_normals, axis=1), 1.0)
    assert lay.seams[1].line == 5 and lay.seams[1].length_mm == pytest.approx(np.hypot(100, 0.5))


def test_json_with_one_normal_per_seam_or_per_point(tmp_path: Path) -> None:
    doc = {
        "frame": "part",
        "units": "mm",
        "seams": [
            {
                "id": "a",
                "points": [[0, 0, 0], [100, 0, 0]],
                "skin_normal": [0, 0, 1],
                "wall_normal": [[0, -1, 0], [0, -1, 0]],
            },
            {
                "id": "b",
                "points": [[0, 30, 0], [50, 30, 0], [100, 30, 0]],
                "skin_normal": [0, 0, 1],
                "wall_normal": [0, 1, 0],
            },
        ],
    }
    path = tmp_path / "design.json"
    path.write_text(json.dumps(doc, indent=1))
    lay = load_layout(path)
    assert lay.has_normals and lay.seams[1].wall_normals.shape == (3, 3)


@pytest.mark.parametrize(
    ("body", "line", "what"),
    [
        (HEADER + ",nx\n" + "a,0,0,0,1\n", 1, "unknown column 'nx'"),
        ("seam,x,y\na,0,0\n", 1, "missing column(s) z"),
        (HEADER + ",skin_nx,skin_ny\na,0,0,0,0,0\n", 1, "missing column(s) skin_nz"),
        (HEADER + "\n", 1, "no seam rows"),
        (HEADER + "\n" + _rows("a", 0) + "b,0,1\n", 5, "expected 4 fields, got 3"),
        (HEADER + "\n" + _rows("a", 0) + "b,0,abc,0\n", 5, "y: 'abc' is not a number"),
        (HEADER + "\n" + _rows("a", 0) + "b,0,nan,0\nb,1,1,0\n", 5, "y is 'nan'"),
        (HEADER + "\n" + _rows("a", 0) + "b,0,9,0\n" + _rows("c", 50), 5, "1 distinct point"),
        (HEADER + "\n" + _rows("a", 0) + _rows("b", 30) + _rows("a", 60), 8, "not contiguous"),
        (HEADER + "\n" + _rows("a", 0) + "b,0,30,0\nb,3,30,0\n", 5, "is 3 mm long"),
        (HEADER + "\n" + _rows("a", 0, length=0.6) + _rows("b", 0.03, length=0.6), 2, "metres"),
        (HEADER + ",skin_nx,skin_ny,skin_nz\na,0,0,0,0,0,0.5\n", 2, "length 0.5"),
        ("\n\n" + HEADER + "\n" + _rows("a", 0), 1, "header must be the first line"),
    ],
)
def test_bad_csv_gets_file_line_and_problem(
    tmp_path: Path, body: str, line: int, what: str
) -> None:
    text = _error(_csv(tmp_path, body))
    assert f"design.csv:{line}: " in text and what in text, text


def _json(tmp_path: Path, seams: object, **top: object) -> Path:
    path = tmp_path / "design.json"
    path.write_text(json.dumps({"frame": "part", "units": "mm", "seams": seams, **top}, indent=1))
    return path


GOOD = {"id": "a", "points": [[0, 0, 0], [100, 0, 0]]}


@pytest.mark.parametrize(
    ("seams", "top", "what"),
    [
        ([GOOD, {**GOOD, "points": [[0, 30, 0], [100, 30, 0]]}], {}, "duplicate seam id 'a'"),
        ([GOOD, {"id": "b", "points": [[0, 9, 0], [1, 9, float("nan")]]}], {}, "must be finite"),
        ([GOOD, {"id": "b", "pts": [[0, 9, 0]]}], {}, "unknown key"),
        ([GOOD, {"id": "b", "points": [[0, 9, 0]]}], {}, "1 distinct point"),
        ([{**GOOD, "wall_normal": [[0, 1, 0]] * 3}], {}, "3 vectors for 2 points"),
        ([GOOD], {"units": "m"}, "must be in mm"),
        ([GOOD], {"origin": [0, 0, 0]}, "unknown key"),
    ],
)
def test_bad_json_gets_file_line_key_and_problem(
    tmp_path: Path, seams: object, top: dict, what: str
) -> None:
    text = _error(_json(tmp_path, seams, **top))
    assert what in text, text
    assert "design.json:" in text and text.split("design.json:")[1].split(":")[0].isdigit(), text


def test_json_syntax_error_names_the_line(tmp_path: Path) -> None:
    path = tmp_path / "design.json"
    path.write_text('{"seams": [\n  {"id": "a",\n   "points": [[0, 0, 0] [1, 0, 0]]}\n]}\n')
    assert "design.json:3: not valid JSON" in _error(path)


def _placement(tmp_path: Path, matrix: object, **extra: object) -> Path:
    path = tmp_path / "tracker_from_part.yaml"
    doc = {"gluekit": 1, "kind": "tracker_from_part", **extra, "tracker_from_part": matrix}
    path.write_text(json.dumps(doc, indent=1))  # JSON is YAML
    return path


def test_tracker_from_part_file_is_read_and_checked_rigid(tmp_path: Path) -> None:
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    mat = np.eye(4)
    mat[:3, :3], mat[:3, 3] = rot, [1200.0, -300.0, 50.0]
    assert np.allclose(load_tracker_from_part(_placement(tmp_path, mat.tolist())), mat)
    scaled = mat.copy()
    scaled[:3, :3] *= 1.001
    with pytest.raises(ValueError, match=r"tracker_from_part.yaml:\d+: tracker_from_part: the 3x3"):
        load_tracker_from_part(_placement(tmp_path, scaled.tolist()))
    with pytest.raises(ValueError, match="kind is 'robot_from_tracker'"):
        load_tracker_from_part(_placement(tmp_path, mat.tolist(), kind="robot_from_tracker"))
    with pytest.raises(ValueError, match="expected a 4x4"):
        load_tracker_from_part(_placement(tmp_path, mat[:3].tolist()))


def test_params_resolve_paths_against_the_recipe_folder(tmp_path: Path) -> None:
    (tmp_path / "nominal").mkdir()
    _csv(tmp_path / "nominal", HEADER + "\n" + _rows("a", 0) + _rows("b", 30), name="P1.csv")
    _placement(tmp_path, np.eye(4).tolist())
    values = {"seams": "nominal/P1.csv", "tracker_from_part": "tracker_from_part.yaml"}
    params = NominalParams.model_validate(values, context={"base_dir": tmp_path})
    assert [s.id for s in params.layout.seams] == ["a", "b"]
    assert params.layout.file == str((tmp_path / "nominal" / "P1.csv").resolve())
    assert np.allclose(params.given_tracker_from_part, np.eye(4))
    with pytest.raises(ValidationError) as info:
        NominalParams.model_validate(values)  # relative to the CWD: not there
    errors = {e["loc"]: e["msg"] for e in info.value.errors()}
    assert "cannot read the nominal file" in errors[("seams",)]
    assert "cannot read the tracker_from_part file" in errors[("tracker_from_part",)]


def test_params_report_a_bad_file_under_its_key(tmp_path: Path) -> None:
    good = _csv(tmp_path, HEADER + "\n" + _rows("a", 0) + _rows("b", 30))
    bad = _placement(tmp_path, (2 * np.eye(4)).tolist())
    with pytest.raises(ValidationError) as info:
        NominalParams.model_validate({"seams": str(good), "tracker_from_part": str(bad)})
    (err,) = info.value.errors()
    assert err["loc"] == ("tracker_from_part",) and "not a rotation" in err["msg"]


def test_params_compare_and_pickle_with_their_design(tmp_path: Path) -> None:
    import pickle

    path = _csv(tmp_path, HEADER + "\n" + _rows("a", 0) + _rows("b", 30))
    params = NominalParams.model_validate({"seams": str(path)})
    back = pickle.loads(pickle.dumps(params))  # batch workers get their params pickled
    assert back == params and hash(back) == hash(params)
    assert [s.id for s in back.layout.seams] == ["a", "b"]
    assert params != NominalParams.model_validate({"seams": str(path), "match_mm": 10.0})


def test_seam_kinds_load_from_a_csv_column_and_a_json_key(tmp_path: Path) -> None:
    body = HEADER + ",kind\n" + "a,0,0,0,Web\na,100,0,0,web\nb,0,30,0,step\nb,100,30,0, STEP\n"
    lay = load_layout(_csv(tmp_path, body))
    assert [s.kind for s in lay.seams] == ["web", "step"]
    path = _json(
        tmp_path, [{**GOOD, "kind": "step"}, {**GOOD, "id": "b", "points": [[0, 9, 0], [80, 9, 0]]}]
    )
    assert [s.kind for s in load_layout(path).seams] == ["step", None]


@pytest.mark.parametrize(
    ("body", "line", "what"),
    [
        (
            HEADER + ",kind\na,0,0,0,web\na,100,0,0,flange\n",
            3,
            "kind 'flange'; expected web or step",
        ),
        (HEADER + ",kind\na,0,0,0,web\na,100,0,0,step\n", 3, "kind 'step' after 'web'"),
    ],
)
def test_bad_seam_kinds_get_file_line_and_problem(
    tmp_path: Path, body: str, line: int, what: str
) -> None:
    text = _error(_csv(tmp_path, body))
    assert f"design.csv:{line}: " in text and what in text, text
    text = _error(_json(tmp_path, [{**GOOD, "kind": "hat"}]))
    assert "seams[0].kind: seam 'a': kind 'hat'; expected web or step" in text, text


SEC = HEADER + ",kind,wall_mm,flange_mm,height_mm\n"
EDGE_AB = "e,0,0,0,edge,,,\ne,9,0,0,edge,,,\n"
EDGE = "e,-50,-100,0,edge,,,\ne,250,-100,0,edge,,,\ne,250,100,0,edge,,,\ne,-50,100,0,edge,,,\n"


def test_sections_and_the_outline_load_from_csv_and_json(tmp_path: Path) -> None:
    body = SEC + "a,0,0,0,step,3.2,12,19.6\na,100,0,0,step,,,\nb,0,30,0,web,30,,30\n"
    body += "b,100,30,0,web,30,,30\n" + EDGE
    lay = load_layout(_csv(tmp_path, body))
    a, b = lay.seams
    assert (a.wall_mm, a.flange_mm, a.height_mm) == (3.2, 12.0, 19.6)
    assert b.wall_mm == 30.0 and math.isnan(b.flange_mm) and b.height_mm == 30.0
    assert lay.outline is not None and lay.outline.shape == (4, 3) and lay.has_sections
    assert lay.outline[2].tolist() == [250.0, 100.0, 0.0]
    # without them (older files): unknown
    old = load_layout(_csv(tmp_path, HEADER + "\n" + _rows("a", 0.0), name="old.csv"))
    assert old.outline is None and not old.has_sections and math.isnan(old.seams[0].wall_mm)
    outline = [[-50, -100, 0], [250, -100, 0], [250, 100, 0]]
    path = _json(tmp_path, [{**GOOD, "wall_mm": 2.5, "flange_mm": None}], outline=outline)
    lay = load_layout(path)
    assert lay.seams[0].wall_mm == 2.5 and math.isnan(lay.seams[0].flange_mm)
    assert lay.outline is not None and lay.outline.tolist() == outline


@pytest.mark.parametrize(
    ("body", "line", "what"),
    [
        (
            SEC + "a,0,0,0,step,3,,\na,100,0,0,step,4,,\n",
            3,
            "wall_mm 4 after 3: one value per seam",
        ),
        (SEC + "a,0,0,0,step,x,,\na,100,0,0,step,,,\n", 2, "wall_mm: 'x' is not a number"),
        (SEC + "a,0,0,0,step,,-1,\na,100,0,0,step,,,\n", 2, "flange_mm is '-1': expected mm in"),
        (SEC + "a,0,0,0,step,,,nan\na,100,0,0,step,,,\n", 2, "height_mm is 'nan'"),
        (
            SEC + "e,0,0,0,edge,,,\na,0,0,0,step,,,\na,100,0,0,step,,,\ne,9,9,0,edge,,,\n",
            3,
            "the outline's (kind edge) rows are not contiguous",
        ),
        (
            SEC + "a,0,0,0,step,,,\na,100,0,0,step,,,\ne,0,0,0,edge,,,\ne,9,0,0,edge,,,\n",
            4,
            "at least 3",
        ),
        (
            SEC + "a,0,0,0,step,,,\na,100,0,0,step,,,\n" + EDGE_AB + "f,9,9,0,edge,,,\n",
            4,
            "one outline, one id",
        ),
        (
            SEC + "a,0,0,0,step,,,\na,100,0,0,step,,,\n" + "e,0,0,0,edge,,,\ne,.1,0,0,edge,,,\n"
            "e,0,.1,0,edge,,,\n",
            4,
            "coordinates in metres?",
        ),
        (
            SEC + "e,0,0,0,edge,,,\ne,90,0,0,edge,,,\ne,0,90,0,edge,,,\n",
            1,
            "no seam rows, only the outline",
        ),
    ],
)
def test_bad_sections_and_outlines_get_file_line_and_problem(
    tmp_path: Path, body: str, line: int, what: str
) -> None:
    text = _error(_csv(tmp_path, body))
    assert f"design.csv:{line}: " in text and what in text, text


def test_bad_json_sections_and_outlines(tmp_path: Path) -> None:
    text = _error(_json(tmp_path, [{**GOOD, "height_mm": "tall"}]))
    assert "seams[0].height_mm: height_mm: 'tall' is not a number" in text, text
    text = _error(_json(tmp_path, [GOOD], outline=[[0, 0, 0], [100, 0, 0]]))
    assert "outline: the outline has 2 distinct point(s): at least 3 needed" in text, text
    text = _error(_json(tmp_path, [GOOD], outline=[[0, 0], [100, 0, 0], [0, 9, 9]]))
    assert "outline[0]: expected [x, y, z] numbers" in text, text
