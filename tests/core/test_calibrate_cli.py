"""`gluekit calibrate` on the sample set and on broken inputs."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from gluekit_plugins.sim.nozzle import poses_csv
from gluekit_testkit.rotations import rotation_error_deg

from gluekit.api import apply_transform, invert_transform
from gluekit.calibrate import main, read_poses_csv
from gluekit.errors import InputError
from gluekit.geometry.rotations import (
    abb_quaternion_from_rotation,
    rotation_from_fanuc_wpr_deg,
    rotation_from_kuka_abc_deg,
)

SAMPLES = Path(__file__).resolve().parents[2] / "samples" / "calibration"


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("calib")
    scans = sorted(str(p) for p in SAMPLES.glob("nozzle_*.ply"))
    assert main(["tcp", str(SAMPLES / "touch_poses.csv"), "-o", str(out / "tcp.yaml")]) == 0
    rc = main(
        [
            "nozzle",
            *scans,
            "--poses",
            str(SAMPLES / "nozzle_poses.csv"),
            "--tcp",
            str(out / "tcp.yaml"),
            "-o",
            str(out / "rft.yaml"),
        ]
    )
    assert rc == 0
    return out


def _load(path: Path) -> dict:
    return yaml.safe_load(path.read_text(encoding="utf-8"))


def test_sample_set_calibrates_to_the_truth(calibrated: Path) -> None:
    truth = json.loads((SAMPLES / "truth.json").read_text())
    tcp = _load(calibrated / "tcp.yaml")
    rft = _load(calibrated / "rft.yaml")
    tcp_err = np.linalg.norm(
        np.array(tcp["flange_from_tcp"])[:3, 3] - np.array(truth["flange_from_tcp"])[:3, 3]
    )
    assert tcp_err < 0.05
    true_rft = np.array(truth["robot_from_tracker"])
    est = np.array(rft["robot_from_tracker"])
    assert rotation_error_deg(est, true_rft) < 0.005
    panel = apply_transform(invert_transform(true_rft), np.array([[1800.0, 0, 400]]))
    assert np.linalg.norm(apply_transform(est, panel) - [1800.0, 0, 400]) < 0.05
    assert len(rft["residuals_mm"]) == 6 and rft["rms_mm"] < 0.05
    assert rft["kind"] == "robot_from_tracker" and rft["gluekit"] == 1
    assert len(rft["inputs"]) == 8 and all(len(i["sha256"]) == 64 for i in rft["inputs"])


def test_committed_sample_files_match_a_fresh_run(calibrated: Path) -> None:
    for name, fresh in (("flange_from_tcp", "tcp.yaml"), ("robot_from_tracker", "rft.yaml")):
        committed = np.array(_load(SAMPLES / f"{name}.yaml")[name])
        np.testing.assert_allclose(np.array(_load(calibrated / fresh)[name]), committed, atol=1e-6)


def test_refine_and_kuka_csv(tmp_path: Path) -> None:
    poses, conv = read_poses_csv(SAMPLES / "nozzle_poses.csv")
    assert conv == "fanuc_wpr"
    (tmp_path / "kuka.csv").write_text(poses_csv(poses, "kuka_abc"))
    touch = read_poses_csv(SAMPLES / "touch_poses.csv")[0]
    (tmp_path / "touch.csv").write_text(poses_csv(touch, "kuka_abc"))
    assert main(["tcp", str(tmp_path / "touch.csv"), "-o", str(tmp_path / "tcp.yaml")]) == 0
    scans = sorted(str(p) for p in SAMPLES.glob("nozzle_*.ply"))
    rc = main(
        [
            "nozzle",
            *scans,
            "--poses",
            str(tmp_path / "kuka.csv"),
            "--tcp",
            str(tmp_path / "tcp.yaml"),
            "-o",
            str(tmp_path / "rft.yaml"),
            "--refine",
            "--touch",
            str(tmp_path / "touch.csv"),
            "--tcp-out",
            str(tmp_path / "tcp2.yaml"),
        ]
    )
    assert rc == 0
    doc = _load(tmp_path / "rft.yaml")
    assert set(doc["details"]["refine"]["moved"]) == {
        "tcp_mm",
        "robot_from_tracker_mm",
        "robot_from_tracker_deg",
    }
    truth = json.loads((SAMPLES / "truth.json").read_text())
    tcp2 = np.array(_load(tmp_path / "tcp2.yaml")["flange_from_tcp"])
    assert np.linalg.norm(tcp2[:3, 3] - np.array(truth["flange_from_tcp"])[:3, 3]) < 0.05


def test_csv_conventions_match_the_research_note(tmp_path: Path) -> None:
    """FANUC W,P,R: Rz(r)·Ry(p)·Rx(w); KUKA A,B,C: Rz(a)·Ry(b)·Rx(c)."""
    (tmp_path / "f.csv").write_text("x,y,z,w,p,r\n1,2,3,10,20,30\n")
    (tmp_path / "k.csv").write_text("X, Y, Z, A, B, C\n1,2,3,30,20,10\n")
    f = read_poses_csv(tmp_path / "f.csv")[0][0]
    k = read_poses_csv(tmp_path / "k.csv")[0][0]
    np.testing.assert_allclose(f, k, atol=1e-12)
    np.testing.assert_allclose(f[:3, :3], rotation_from_fanuc_wpr_deg(10, 20, 30))
    np.testing.assert_allclose(k[:3, :3], rotation_from_kuka_abc_deg(30, 20, 10))
    a, b, c = np.radians([30, 20, 10])
    rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rx = np.array([[1, 0, 0], [0, np.cos(c), -np.sin(c)], [0, np.sin(c), np.cos(c)]])
    np.testing.assert_allclose(f[:3, :3], rz @ ry @ rx, atol=1e-12)
    mat = ",".join(f"m{i}{j}" for i in range(4) for j in range(4))
    (tmp_path / "m.csv").write_text(mat + "\n" + ",".join(repr(float(v)) for v in f.ravel()) + "\n")
    np.testing.assert_allclose(read_poses_csv(tmp_path / "m.csv")[0][0], f)


def test_abb_quaternion_csv_gives_the_fanuc_calibration(tmp_path: Path) -> None:
    """The sample touch poses written as an ABB controller shows them (x,y,z,q1..q4, six
    decimals) calibrate to the same TCP as the FANUC file; a non-unit quaternion is refused
    with its line."""
    poses = read_poses_csv(SAMPLES / "touch_poses.csv")[0]
    rows = [
        ",".join(f"{v:.6f}" for v in (*p[:3, 3], *abb_quaternion_from_rotation(p))) for p in poses
    ]
    (tmp_path / "abb.csv").write_text("x,y,z,q1,q2,q3,q4\n" + "\n".join(rows) + "\n")
    abb, conv = read_poses_csv(tmp_path / "abb.csv")
    assert conv == "abb_quaternion"
    np.testing.assert_allclose(abb, poses, atol=2e-4)
    assert main(["tcp", str(tmp_path / "abb.csv"), "-o", str(tmp_path / "a.yaml")]) == 0
    assert main(["tcp", str(SAMPLES / "touch_poses.csv"), "-o", str(tmp_path / "f.yaml")]) == 0
    tcp_abb = np.array(_load(tmp_path / "a.yaml")["flange_from_tcp"])
    tcp_fanuc = np.array(_load(tmp_path / "f.yaml")["flange_from_tcp"])
    assert np.linalg.norm(tcp_abb[:3, 3] - tcp_fanuc[:3, 3]) < 0.005
    (tmp_path / "bad.csv").write_text("x,y,z,q1,q2,q3,q4\n" + rows[0] + "\n1,2,3,0.5,0,0,0\n")
    with pytest.raises(InputError, match=r"bad.csv: line 3: q1..q4 have norm 0.5000"):
        read_poses_csv(tmp_path / "bad.csv")


def test_bad_inputs_exit_1_with_a_message(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    (tmp_path / "bad.csv").write_text("x,y,z,q,r,s\n1,2,3,4,5,6\n")
    assert main(["tcp", str(tmp_path / "bad.csv"), "-o", str(tmp_path / "t.yaml")]) == 1
    assert "line 1: header 'x,y,z,q,r,s' is none of" in capsys.readouterr().err
    (tmp_path / "few.csv").write_text("x,y,z,w,p,r\n1,2,3,4,5,6\n1,2,3,4,5,x\n")
    assert main(["tcp", str(tmp_path / "few.csv"), "-o", str(tmp_path / "t.yaml")]) == 1
    assert "few.csv: line 3: not a number" in capsys.readouterr().err
    shutil.copy(SAMPLES / "nozzle_00.ply", tmp_path / "a.ply")
    rc = main(
        [
            "nozzle",
            str(tmp_path / "a.ply"),
            "--poses",
            str(SAMPLES / "nozzle_poses.csv"),
            "--tcp",
            str(SAMPLES / "flange_from_tcp.yaml"),
            "-o",
            str(tmp_path / "r.yaml"),
        ]
    )
    assert rc == 1
    assert "6 poses but 1 scans" in capsys.readouterr().err
    assert not (tmp_path / "r.yaml").exists() and not (tmp_path / "t.yaml").exists()
    assert main(["nozzle"]) == 2
