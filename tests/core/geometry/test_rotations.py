"""Robot Euler/quaternion conventions: round trips, known answers, ±90° pitch."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from gluekit.geometry.rotations import (
    abb_quaternion_from_rotation,
    fanuc_wpr_deg_from_rotation,
    kuka_abc_deg_from_rotation,
    rotation_angle_deg,
    rotation_from_abb_quaternion,
    rotation_from_fanuc_wpr_deg,
    rotation_from_kuka_abc_deg,
)

angle = st.floats(-180.0, 180.0, allow_nan=False)
pitch_regular = st.floats(-89.0, 89.0, allow_nan=False)
unit_quat = st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=4, max_size=4).filter(
    lambda q: np.linalg.norm(q) > 0.1
)


def _rot(q) -> np.ndarray:
    return Rotation.from_quat(np.asarray(q) / np.linalg.norm(q)).as_matrix()


def _wrap(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0


def test_known_fanuc_and_kuka_answers():
    # 90° about fixed Z maps x to y: FANUC R = 90, KUKA A = 90.
    rz = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    assert fanuc_wpr_deg_from_rotation(rz) == pytest.approx((0.0, 0.0, 90.0), abs=1e-12)
    assert kuka_abc_deg_from_rotation(rz) == pytest.approx((90.0, 0.0, 0.0), abs=1e-12)
    # W = 180 (tool pointing down): z maps to -z, y to -y.
    flip = rotation_from_fanuc_wpr_deg(180.0, 0.0, 0.0)
    assert flip == pytest.approx(np.diag([1.0, -1.0, -1.0]), abs=1e-12)
    # FANUC (W,P,R) equals KUKA (C,B,A) and scipy's extrinsic xyz.
    r = rotation_from_fanuc_wpr_deg(10.0, 20.0, 30.0)
    assert r == pytest.approx(rotation_from_kuka_abc_deg(30.0, 20.0, 10.0), abs=1e-12)
    ref = Rotation.from_euler("xyz", [10.0, 20.0, 30.0], degrees=True).as_matrix()
    assert r == pytest.approx(ref, abs=1e-12)


def test_known_abb_quaternion():
    q = abb_quaternion_from_rotation(np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]))
    s = np.sqrt(0.5)
    assert q == pytest.approx((s, 0.0, 0.0, s), abs=1e-12)
    # 180° about x: the scalar part is 0, the pivot branch must be used.
    assert abb_quaternion_from_rotation(np.diag([1.0, -1, -1])) == pytest.approx((0, 1, 0, 0))


@settings(max_examples=300, deadline=None)
@given(unit_quat)
def test_matrix_round_trips(q):
    r = _rot(q)
    for back in (
        rotation_from_fanuc_wpr_deg(*fanuc_wpr_deg_from_rotation(r)),
        rotation_from_kuka_abc_deg(*kuka_abc_deg_from_rotation(r)),
        rotation_from_abb_quaternion(abb_quaternion_from_rotation(r)),
    ):
        assert np.abs(back - r).max() < 1e-9


@settings(max_examples=300, deadline=None)
@given(angle, pitch_regular, angle)
def test_fanuc_angle_round_trip_away_from_gimbal(w, p, r):
    got = fanuc_wpr_deg_from_rotation(rotation_from_fanuc_wpr_deg(w, p, r))
    assert [_wrap(a - b) for a, b in zip(got, (w, p, r), strict=True)] == pytest.approx(
        [0, 0, 0], abs=1e-7
    )


@settings(max_examples=300, deadline=None)
@given(angle, pitch_regular, angle)
def test_kuka_angle_round_trip_matches_scipy(a, b, c):
    got = kuka_abc_deg_from_rotation(rotation_from_kuka_abc_deg(a, b, c))
    assert [_wrap(x - y) for x, y in zip(got, (a, b, c), strict=True)] == pytest.approx(
        [0, 0, 0], abs=1e-7
    )
    ref = Rotation.from_euler("ZYX", [a, b, c], degrees=True).as_matrix()
    assert np.abs(rotation_from_kuka_abc_deg(a, b, c) - ref).max() < 1e-12


@settings(max_examples=200, deadline=None)
@given(angle, st.sampled_from([90.0, -90.0]), angle, st.floats(-1e-7, 1e-7))
def test_pitch_plus_minus_90(w, p, r, eps):
    """At and next to the singularity the angles still rebuild the same rotation."""
    rot = rotation_from_fanuc_wpr_deg(w, p + (eps if p < 0 else -abs(eps)), r)
    for got in (fanuc_wpr_deg_from_rotation(rot), kuka_abc_deg_from_rotation(rot)[::-1]):
        assert abs(abs(got[1]) - 90.0) < 1e-6
        assert rotation_angle_deg(rotation_from_fanuc_wpr_deg(*got), rot) < 1e-6
    if eps == 0.0:
        assert fanuc_wpr_deg_from_rotation(rot)[0] == 0.0  # documented choice W = 0


@settings(max_examples=300, deadline=None)
@given(unit_quat)
def test_abb_quaternion_matches_scipy_up_to_sign(q):
    r = _rot(q)
    got = np.array(abb_quaternion_from_rotation(r))
    x, y, z, w = Rotation.from_matrix(r).as_quat()
    ref = np.array([w, x, y, z])
    assert got[0] >= 0.0
    assert np.linalg.norm(got) == pytest.approx(1.0, abs=1e-12)
    assert min(np.abs(got - ref).max(), np.abs(got + ref).max()) < 1e-9


def test_rejects_non_rotations():
    with pytest.raises(ValueError, match="not a proper rotation"):
        fanuc_wpr_deg_from_rotation(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ValueError, match="zero norm"):
        rotation_from_abb_quaternion([0, 0, 0, 0])
