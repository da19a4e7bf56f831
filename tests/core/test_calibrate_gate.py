"""The calibration quality gate: a calibration outside its limits is never written.

The mixed-up header case of issue 14: the sample's FANUC W,P,R poses under a KUKA
``a,b,c`` header gave a TCP 119 mm RMS off and exit 0. Now: exit 1, nothing written,
the worst poses named and a hint that names the reading that fits.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gluekit.calibrate import main

SAMPLES = Path(__file__).resolve().parents[2] / "samples" / "calibration"
SCANS = sorted(str(p) for p in SAMPLES.glob("nozzle_*.ply"))


def _kuka_header(src: Path, dst: Path) -> Path:
    lines = src.read_text().splitlines()
    dst.write_text("\n".join(["x,y,z,a,b,c", *lines[1:]]) + "\n")
    return dst


def test_tcp_with_a_mixed_up_header_is_refused_with_a_hint(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    poses = _kuka_header(SAMPLES / "touch_poses.csv", tmp_path / "touch.csv")
    out = tmp_path / "tcp.yaml"
    assert main(["tcp", str(poses), "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert not out.exists()
    assert "NOT written" in err and "exceeds the limit 0.1 mm" in err
    assert "worst: pose 4 (touch.csv line 5)" in err
    assert "hint: read as FANUC x,y,z,w,p,r the poses fit with rms 0.02" in err


def test_nozzle_with_a_mixed_up_header_is_refused_with_a_hint(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    poses = _kuka_header(SAMPLES / "nozzle_poses.csv", tmp_path / "nozzle.csv")
    out = tmp_path / "rft.yaml"
    tcp = SAMPLES / "flange_from_tcp.yaml"
    assert main(["nozzle", *SCANS, "--poses", str(poses), "--tcp", str(tcp), "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert not out.exists() and "robot_from_tracker NOT written" in err
    assert "hint: read as FANUC x,y,z,w,p,r the poses fit with rms 0.00" in err


def test_limits_from_flags_and_from_the_cell(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    poses, out = SAMPLES / "touch_poses.csv", tmp_path / "tcp.yaml"
    # the sample TCP has rms 0.023 mm: within the default, outside a 0.01 mm limit
    assert main(["tcp", str(poses), "-o", str(out), "--max-rms-mm", "0.01"]) == 1
    assert not out.exists() and "exceeds the limit 0.01 mm" in capsys.readouterr().err
    cell = tmp_path / "cell.yaml"
    cell.write_text("gluekit: 1\ncalibration:\n  limits: {tcp_max_residual_mm: 0.03}\n")
    assert main(["tcp", str(poses), "-o", str(out), "--cell", str(cell)]) == 1
    assert "1 of 6 inputs over the per-pose limit 0.03 mm" in capsys.readouterr().err
    assert main(["tcp", str(poses), "-o", str(out)]) == 0 and out.is_file()


def test_nozzle_refuses_a_tcp_file_outside_its_limits(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "tcp.yaml"
    bad.write_text(
        (SAMPLES / "flange_from_tcp.yaml")
        .read_text()
        .replace("rms_mm: 0.022643552", "rms_mm: 119.2")
    )
    out = tmp_path / "rft.yaml"
    poses = SAMPLES / "nozzle_poses.csv"
    assert main(["nozzle", *SCANS, "--poses", str(poses), "--tcp", str(bad), "-o", str(out)]) == 1
    assert "rms 119.2000 mm exceeds the cell's limit 0.1 mm" in capsys.readouterr().err
    assert not out.exists()


def test_a_missing_transform_is_identity_said_once_and_silent_with_calibration_none() -> None:
    """Process, post and reach all ask for the calibration: one warning per key and run."""
    from types import SimpleNamespace

    from gluekit.calibration import calibration_transform
    from gluekit.plugin import RunContext

    ctx = RunContext(cell=SimpleNamespace(calibration_none=False))
    for _ in range(3):
        assert np.array_equal(calibration_transform(ctx, "flange_from_tcp"), np.eye(4))
    assert [m.text for m in ctx.messages] == [
        "no flange_from_tcp in the calibration: the TCP is taken at the flange"
    ]
    quiet = RunContext(cell=SimpleNamespace(calibration_none=True))
    calibration_transform(quiet, "robot_from_tracker")
    assert quiet.messages == []
    bad = RunContext(calibration={"robot_from_tracker": np.diag([2.0, 1, 1, 1])})
    with pytest.raises(ValueError, match="calibration robot_from_tracker: the 3x3 part"):
        calibration_transform(bad, "robot_from_tracker")
