"""inspection.json is typed: the model refuses what the contract forbids; its docs stay fresh."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest

from gluekit.inspection.result import (
    InspectionResult,
    schema_markdown,
    validate_inspection,
    write_inspection,
)

REPO = Path(__file__).resolve().parents[3]


def test_docs_are_generated_from_the_model() -> None:
    on_disk = (REPO / "docs" / "inspection-schema.md").read_text()
    assert on_disk == schema_markdown() + "\n", "run `make reference` to regenerate it"


def _bad(good: dict, where: str, value: object) -> dict:
    data = copy.deepcopy(good)
    node = data
    *path, last = where.split(".")
    for key in path:
        node = node[int(key)] if key.isdigit() else node[key]
    node[last] = value
    return data


@pytest.mark.parametrize(
    ("where", "value", "problem"),
    [
        ("status", "held", "status"),
        ("schema", "gluekit.inspection/0", "schema"),
        ("seams.0.verdict", "ok", "seams.0.verdict"),
        ("seams.0.stations.s_mm", [0.0, 2.5], "seams.0.stations"),
        ("seams.0.stations.present", [True], "seams.0.stations"),
        ("seams.0.defects.0.kind", "hole", "seams.0.defects.0.kind"),
        ("registration.overlap", 1.5, "registration.overlap"),
    ],
)
def test_the_model_refuses_what_the_contract_forbids(
    inspected: dict, where: str, value: object, problem: str
) -> None:
    problems = validate_inspection(_bad(inspected, where, value))
    assert any(p.startswith(problem) for p in problems), problems


def test_write_refuses_an_invalid_inspection(inspected: dict, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="status"):
        write_inspection(tmp_path / "inspection.json", {**inspected, "status": "ok"})
    assert not (tmp_path / "inspection.json").exists()
    path = write_inspection(tmp_path / "inspection.json", inspected)
    back = InspectionResult.model_validate_json(Path(path).read_text())
    assert back.status == "rework" and back.plan.sha256 and back.after_scan.points > 0
