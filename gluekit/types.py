"""Data types that cross stage boundaries.

Every type is a frozen dataclass of float64 numpy arrays, made read-only in
``__post_init__``. Lengths are millimetres, angles degrees at the boundaries,
times seconds. Each geometric type names the frame its coordinates are in
(``"scan"`` for the input scan's own coordinates, ``"robot"`` for the robot's
base/user frame after the process stage).

Why frozen arrays: a plugin must never mutate what another stage handed it;
a read-only array turns such a bug into an immediate error.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import BSpline

from gluekit.geometry.polyline import arc_length_mm

#: The one float-array alias (exported by ``gluekit.api``): float64, shape in each docstring.
FloatArray = NDArray[np.float64]
SeamKind = Literal["web", "step"]


def _check_kind(kind: object, where: str) -> None:
    """ValueError unless ``kind`` is a ``SeamKind`` (or None: not known)."""
    if kind not in (None, "web", "step"):
        raise ValueError(f"{where}: kind {kind!r}; expected web or step")


def frozen_array(value: Any, shape: tuple[int | None, ...], name: str) -> FloatArray:
    """Return ``value`` as a read-only float64 array, checking its shape.

    ``None`` in ``shape`` matches any length.
    """
    arr = np.array(value, dtype=np.float64)
    if arr.ndim != len(shape) or any(
        want is not None and got != want for got, want in zip(arr.shape, shape, strict=True)
    ):
        want_txt = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name}: expected shape {want_txt}, got {arr.shape}")
    arr.setflags(write=False)
    return arr


def _optional(value: Any, shape: tuple[int | None, ...], name: str, n: int) -> FloatArray | None:
    if value is None:
        return None
    arr = frozen_array(value, shape, name)
    if arr.shape[0] != n:
        raise ValueError(f"{name}: expected {n} rows to match points, got {arr.shape[0]}")
    return arr


@dataclass(frozen=True, slots=True)
class Cloud:
    """A point cloud.

    points : (N, 3) float64, mm, in ``frame``.
    normals : optional (N, 3) float64 unit vectors, in ``frame``.
    colors : optional (N, 3) float64 RGB in [0, 1].
    intensity : optional (N,) float64, sensor units.
    extra : other per-point properties by name, each (N,) or (N, k).
    """

    points: FloatArray
    frame: str = "scan"
    normals: FloatArray | None = None
    colors: FloatArray | None = None
    intensity: FloatArray | None = None
    extra: dict[str, FloatArray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        pts = frozen_array(self.points, (None, 3), "Cloud.points")
        n = pts.shape[0]
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "normals", _optional(self.normals, (None, 3), "Cloud.normals", n))
        object.__setattr__(self, "colors", _optional(self.colors, (None, 3), "Cloud.colors", n))
        object.__setattr__(
            self, "intensity", _optional(self.intensity, (None,), "Cloud.intensity", n)
        )
        extra = {}
        for key, val in self.extra.items():
            arr = np.array(val)
            if arr.shape[:1] != (n,):
                raise ValueError(f"Cloud.extra[{key!r}]: expected {n} rows, got {arr.shape}")
            arr.setflags(write=False)
            extra[key] = arr
        object.__setattr__(self, "extra", extra)

    def __len__(self) -> int:
        return int(self.points.shape[0])

    def select(self, mask_or_index: NDArray[Any]) -> Cloud:
        """Return the sub-cloud picked by a boolean mask or an index array."""
        idx = np.asarray(mask_or_index)

        def pick(a: FloatArray | None) -> FloatArray | None:
            return None if a is None else a[idx]

        return Cloud(
            points=self.points[idx],
            frame=self.frame,
            normals=pick(self.normals),
            colors=pick(self.colors),
            intensity=pick(self.intensity),
            extra={k: v[idx] for k, v in self.extra.items()},
        )


@dataclass(frozen=True, slots=True)
class SeamPoints:
    """Support points of one seam, as an extractor found them.

    id : stable seam id, e.g. ``"s03-left"``.
    kind : ``"web"`` (tall wall) or ``"step"`` (flange edge).
    points : (N, 3) float64, mm, in ``frame``; ordered along the seam when
        ``ordered`` is true.
    skin_normals, wall_normals : (N, 3) unit vectors pointing out of the
        material into the air, in ``frame``.
    stringer, side : labels of the stringer and which side of it.
    wall_height_mm : height of the wall above the skin at this corner.
    gaps_mm : (G, 2) arc-length intervals [start, end] (mm, from the first
        point) that were bridged because no data was there.
    """

    id: str
    kind: SeamKind
    points: FloatArray
    skin_normals: FloatArray
    wall_normals: FloatArray
    frame: str = "scan"
    stringer: str = ""
    side: str = ""
    ordered: bool = True
    wall_height_mm: float = float("nan")
    gaps_mm: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))

    def __post_init__(self) -> None:
        pts = frozen_array(self.points, (None, 3), f"SeamPoints[{self.id}].points")
        n = pts.shape[0]
        _check_kind(self.kind, f"SeamPoints[{self.id}]")
        object.__setattr__(self, "points", pts)
        for name in ("skin_normals", "wall_normals"):
            arr = frozen_array(getattr(self, name), (None, 3), f"SeamPoints[{self.id}].{name}")
            if arr.shape[0] != n:
                raise ValueError(f"SeamPoints[{self.id}].{name}: expected {n} rows")
            object.__setattr__(self, name, arr)
        gaps = frozen_array(np.reshape(self.gaps_mm, (-1, 2)), (None, 2), "gaps_mm")
        object.__setattr__(self, "gaps_mm", gaps)


@dataclass(frozen=True, slots=True)
class FitStats:
    """Quality of a fitted seam against its support points (mm)."""

    rms_mm: float
    max_mm: float
    coverage: float = 1.0
    gaps_bridged: int = 0


@dataclass(frozen=True, slots=True)
class Curve:
    """A fitted seam: a clamped B-spline (a polyline is degree 1).

    knots : (K,) float64, the full clamped knot vector, parameter u in [0, 1].
    control_points : (C, 3) float64, mm, in ``frame``; K = C + degree + 1.
    normal_u : (S,) increasing parameters at which the face normals are known.
    skin_normals, wall_normals : (S, 3) unit normals at ``normal_u``, pointing
        into the air, in ``frame``; interpolate with ``normals_at``.
    gaps_mm : (G, 2) bridged arc-length intervals, as in ``SeamPoints``.
    """

    seam_id: str
    kind: SeamKind
    degree: int
    knots: FloatArray
    control_points: FloatArray
    normal_u: FloatArray
    skin_normals: FloatArray
    wall_normals: FloatArray
    fit: FitStats
    frame: str = "scan"
    stringer: str = ""
    side: str = ""
    closed: bool = False
    gaps_mm: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))

    def __post_init__(self) -> None:
        ctrl = frozen_array(self.control_points, (None, 3), f"Curve[{self.seam_id}].control_points")
        knots = frozen_array(self.knots, (None,), f"Curve[{self.seam_id}].knots")
        if knots.shape[0] != ctrl.shape[0] + self.degree + 1:
            raise ValueError(
                f"Curve[{self.seam_id}]: {knots.shape[0]} knots for {ctrl.shape[0]} control "
                f"points of degree {self.degree}; expected {ctrl.shape[0] + self.degree + 1}"
            )
        object.__setattr__(self, "control_points", ctrl)
        object.__setattr__(self, "knots", knots)
        nu = frozen_array(self.normal_u, (None,), "normal_u")
        object.__setattr__(self, "normal_u", nu)
        for name in ("skin_normals", "wall_normals"):
            arr = frozen_array(getattr(self, name), (nu.shape[0], 3), name)
            object.__setattr__(self, name, arr)
        object.__setattr__(
            self, "gaps_mm", frozen_array(np.reshape(self.gaps_mm, (-1, 2)), (None, 2), "gaps_mm")
        )

    @property
    def spline(self) -> BSpline:
        """The curve as a scipy ``BSpline`` of u in [0, 1]."""
        return BSpline(self.knots, self.control_points, self.degree, extrapolate=False)

    def evaluate(self, u: NDArray[Any], derivative: int = 0) -> FloatArray:
        """Points (or derivatives) at parameters ``u``; (M, 3), mm, in ``frame``."""
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        spl = self.spline if derivative == 0 else self.spline.derivative(derivative)
        return np.asarray(spl(u), dtype=float)

    def arc_length_table(self, n: int = 2000) -> tuple[FloatArray, FloatArray]:
        """Dense (u, s_mm) table of cumulative arc length along the curve."""
        u = np.linspace(0.0, 1.0, max(n, 2 * self.control_points.shape[0] + 2))
        p = self.evaluate(u)
        s = arc_length_mm(p)
        return u, s

    @property
    def length_mm(self) -> float:
        """Arc length of the curve, mm."""
        return float(self.arc_length_table()[1][-1])

    def sample(self, step_mm: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Samples at most ``step_mm`` apart along the arc.

        Returns (u (M,), s_mm (M,), points (M, 3) in ``frame``); the first and
        last samples are the curve's ends.
        """
        u_tab, s_tab = self.arc_length_table()
        length = s_tab[-1]
        m = max(2, int(np.ceil(length / step_mm)) + 1)
        for _ in range(4):  # the table is a chord sum: where it falls short, add samples
            s = np.linspace(0.0, length, m)
            u = np.interp(s, s_tab, u_tab)
            pts = self.evaluate(u)
            worst = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).max(initial=0.0))
            if worst <= step_mm:
                break
            m = int(np.ceil(m * worst / step_mm)) + 1
        return u, s, pts

    def normals_at(self, u: NDArray[Any]) -> tuple[FloatArray, FloatArray]:
        """Skin and wall unit normals at parameters ``u`` (linear, renormalised)."""
        u = np.asarray(u, dtype=float)

        def interp(vecs: FloatArray) -> FloatArray:
            if vecs.shape[0] == 1:
                out = np.repeat(vecs, u.shape[0], axis=0)
            else:
                out = np.stack([np.interp(u, self.normal_u, vecs[:, k]) for k in range(3)], 1)
            return out / np.linalg.norm(out, axis=1, keepdims=True)

        return interp(self.skin_normals), interp(self.wall_normals)


@dataclass(frozen=True, slots=True)
class GunEvent:
    """Switch the dispensing gun at arc length ``s_mm`` along the path.

    ``lead_s`` is how early the signal is sent before the TCP reaches
    ``s_mm`` (time anticipation); ``pose_index`` is the pose the event is
    attached to in the program.
    """

    s_mm: float
    on: bool
    pose_index: int
    lead_s: float = 0.0
    lead_mm: float = 0.0


@dataclass(frozen=True, slots=True)
class ArmPosture:
    """Which inverse-kinematics branch a 6-axis arm with a spherical wrist takes at one pose.

    Maker-neutral geometric facts, enough with the joint values to write any
    maker's configuration (FANUC CONFIG, KUKA Status, ABB cfx); each has a
    singularity where it changes.

    front : the wrist centre lies in front of the J1 axis (positive x in the
        frame that turns with J1); False: behind it, the arm reaching back over
        the top (shoulder singularity: wrist centre on the J1 axis).
    elbow_up : the wrist centre lies on the forward side of the upper arm (the
        line through the J2 and J3 axes, forward = the side J1's x points to
        when the upper arm is vertical): the forearm is bent forward from the
        stretched arm, elbow up for an arm reaching forward (elbow
        singularity: the stretched arm). KUKA Status bit 1 (A3 ≥ φ), ABB "wrist
        centre in front of the lower arm".
    wrist_flipped : the wrist is bent the other way from the posture with the
        tool pointing down in front of the robot (wrist singularity: J5 = 0).
        On the built-in models it agrees with each maker's J5 rule: FANUC F
        (J5 ≥ 0), KUKA Status bit 2 (A5 < 0), ABB cfx "axis 5 negative".
    """

    front: bool
    elbow_up: bool
    wrist_flipped: bool


@dataclass(frozen=True, slots=True)
class PoseConfig:
    """The arm configuration of one pose as a program writes it, parsed back, maker-neutral.

    text : the configuration as written, e.g. ``"N U T, 0, 0, 0"`` (FANUC),
        ``"S 2,T 42"`` (KUKA), ``"[0,-1,0,1]"`` (ABB confdata); ``""`` when the
        program writes none for this pose.
    front, elbow_up : the ``ArmPosture`` facts the text fixes; None where it
        fixes nothing.
    joint_windows_deg : per joint (6), the half-open interval ``[lo, hi)`` of
        controller angles (degrees) the text allows — J5's sign rule, turn
        numbers, sign bits, quadrants — or None where it allows any angle.

    The reach check solves the written pose and keeps the one solution with
    this posture inside these windows: the joints the controller will take.
    """

    text: str = ""
    front: bool | None = None
    elbow_up: bool | None = None
    joint_windows_deg: tuple[tuple[float, float] | None, ...] = (None,) * 6

    def __post_init__(self) -> None:
        if len(self.joint_windows_deg) != 6:
            raise ValueError(f"PoseConfig: {len(self.joint_windows_deg)} joint windows, expected 6")


TrackMotion = Literal["continuous", "stops"]


@dataclass(frozen=True, slots=True)
class TrackSpec:
    """A linear track (rail) that carries the robot's base: the cell's ``robot: track:``.

    axis : (3,) unit vector, robot (world) frame: the direction the base moves
        as the track's reading grows.
    range_mm : (lower, upper) travel limits as the controller reads the axis, mm.
    max_speed_mm_s : the track's top speed (its speed limit on the controller): the
        coordinated plan keeps within it, ABB programs write it as v_leax.
    zero_mm : the reading at which the base stands at ``robot.world_from_base``.
    coordinated : the controller moves track and arm as one kinematic chain
        (FANUC integrated rail, KUKA mathematically coupled linear unit, ABB
        track coordinated with the robot): positions are written in the world
        frame and the track may move during a linear move. False: the
        controller knows nothing of the track's kinematics; positions are
        written in the frame carried by the track and the track stands still
        while the arm seals.
    motion : ``continuous`` — the track moves with the arm along a seam
        (coordinated cells only); ``stops`` — stop-and-seal: each seam is
        sealed in stretches, the track still during each, the beads
        overlapping by ``overlap_mm`` at the joins.
    overlap_mm : bead overlap at the join of two stretches (``stops``).
    external_axis : which external axis the track is (1 → FANUC ``E1``, KUKA
        ``E1``, ABB ``eax_a``).
    plan_step_mm : the plan tries track positions this far apart over the travel.
    """

    axis: FloatArray
    range_mm: tuple[float, float]
    max_speed_mm_s: float
    zero_mm: float = 0.0
    coordinated: bool = True
    motion: TrackMotion = "continuous"
    overlap_mm: float = 20.0
    external_axis: int = 1
    plan_step_mm: float = 100.0

    def __post_init__(self) -> None:
        axis = np.array(self.axis, dtype=np.float64).reshape(3)
        norm = float(np.linalg.norm(axis))
        if not np.isfinite(norm) or norm < 1e-9:
            raise ValueError(f"TrackSpec.axis: expected a direction, got {axis.tolist()}")
        axis = axis / norm
        axis.setflags(write=False)
        object.__setattr__(self, "axis", axis)
        lo, hi = (float(v) for v in self.range_mm)
        if not lo < hi:
            raise ValueError(f"TrackSpec.range_mm: lower {lo:g} is not below upper {hi:g}")
        object.__setattr__(self, "range_mm", (lo, hi))

    def world_from_carriage(self, track_mm: NDArray[Any]) -> FloatArray:
        """(M, 4, 4) translations by ``(track_mm − zero_mm) · axis``, mm.

        The *carriage* frame is the robot (world) frame carried by the track: it
        coincides with it at ``zero_mm``; at reading e the base is at
        ``world_from_carriage(e) @ world_from_base``. An uncoordinated
        controller's positions are ``carriage_from_tcp``.
        """
        e = np.atleast_1d(np.asarray(track_mm, dtype=np.float64))
        out = np.tile(np.eye(4), (e.shape[0], 1, 1))
        out[:, :3, 3] = (e - self.zero_mm)[:, None] * self.axis
        return out


@dataclass(frozen=True, slots=True)
class ProcessTotals:
    """What the process stage plans for one seam's bead.

    length_mm : gun-on to gun-off along the seam; volume_ml : sealant laid (π r² L);
    time_s : the seam's motion time, the air move from the previous seam included;
    flow_ml_s : flow while the bead runs at its programmed speed (F = π r² V / 1000);
    air_move_mm : straight-line air move from the previous seam's end.
    """

    length_mm: float
    volume_ml: float
    time_s: float
    flow_ml_s: float
    air_move_mm: float = 0.0


#: ``ToolPath.kind`` of a scanner pass (``gluekit scanpath``): no gun, no dispenser I/O.
SCAN_PASS = "scan"


@dataclass(frozen=True, slots=True)
class ToolPath:
    """Poses of the tool centre point along one seam.

    poses : (M, 4, 4) float64, ``frame_from_tcp`` transforms, mm. Tool
        convention: z is the tool axis pointing out of the nozzle towards the
        work (into the corner), x is the direction of travel.
    s_mm : (M,) arc length along the seam of each pose (approach/retract
        poses repeat the end values).
    roles : one of ``approach, lead_in, bead, lead_out, retract`` per pose.
    speed_mm_s : (M,) programmed TCP speed arriving at each pose.
    flow_ml_s : (M,) dispensed flow on the segment arriving at each pose.
    bead_radius_mm : bead radius of the process (flow F = π r² V / 1000).
    process : the process stage's totals for this seam (None before it ran).
    meta : plugin-private notes (the frames' ordering, reversal); nothing core reads.
    joints_deg : (M, 6) the arm's joint solution at each pose, controller
        terms (what the teach pendant shows), degrees, or None; attached by a
        check's ``solve`` step before the post, so the post writes the
        configuration the check verifies.
    postures : the ``ArmPosture`` of each of the M poses with ``joints_deg``
        (empty when the robot model cannot tell).
    track_mm : (M,) the linear track's position at each pose (the extended
        axis as the controller reads it, mm; see ``TrackSpec``), or None in a
        cell without a track; attached by the solve step with ``joints_deg``.
    part : 0 for a whole seam; k ≥ 1 for the k-th part of a seam cut into
        stretches (stop-and-seal on a track, or a seam split between robot
        stations; ``gluekit.parts``), in bead order. ``seam_id`` stays the
        seam's; ``key`` tells the parts apart.
    """

    seam_id: str
    poses: FloatArray
    s_mm: FloatArray
    roles: tuple[str, ...]
    frame: str = "scan"
    speed_mm_s: FloatArray | None = None
    flow_ml_s: FloatArray | None = None
    bead_radius_mm: float = 0.0
    gun_events: tuple[GunEvent, ...] = ()
    kind: str = "web"
    meta: dict[str, Any] = field(default_factory=dict)
    joints_deg: FloatArray | None = None
    postures: tuple[ArmPosture, ...] = ()
    track_mm: FloatArray | None = None
    part: int = 0
    process: ProcessTotals | None = None  # last: positional construction stays as it was

    def __post_init__(self) -> None:
        poses = frozen_array(self.poses, (None, 4, 4), f"ToolPath[{self.seam_id}].poses")
        m = poses.shape[0]
        object.__setattr__(self, "poses", poses)
        object.__setattr__(self, "s_mm", frozen_array(self.s_mm, (m,), "ToolPath.s_mm"))
        if len(self.roles) != m:
            raise ValueError(f"ToolPath[{self.seam_id}]: {len(self.roles)} roles for {m} poses")
        object.__setattr__(self, "roles", tuple(self.roles))
        for name in ("speed_mm_s", "flow_ml_s", "track_mm"):
            val = getattr(self, name)
            if val is not None:
                object.__setattr__(self, name, frozen_array(val, (m,), f"ToolPath.{name}"))
        if self.joints_deg is not None:
            q = frozen_array(self.joints_deg, (m, 6), f"ToolPath[{self.seam_id}].joints_deg")
            object.__setattr__(self, "joints_deg", q)
        object.__setattr__(self, "postures", tuple(self.postures))
        if self.postures and (self.joints_deg is None or len(self.postures) != m):
            raise ValueError(
                f"ToolPath[{self.seam_id}]: {len(self.postures)} postures for {m} poses "
                f"({'with' if self.joints_deg is not None else 'without'} joints_deg)"
            )

    @property
    def positions(self) -> FloatArray:
        """(M, 3) TCP positions, mm, in ``frame``."""
        return self.poses[:, :3, 3]

    @property
    def key(self) -> str:
        """The path's key in a program's read-back: ``seam_id``, or ``seam_id#k`` for part k."""
        return self.seam_id if self.part == 0 else f"{self.seam_id}#{self.part}"


@dataclass(frozen=True, slots=True)
class Program:
    """A robot program as the post-processor wrote it.

    files : file name → text (CRLF line ends where the controller wants
        them); the orchestrator writes them under ``programs/``.
    readback : path key (``ToolPath.key``: the seam id, ``#k`` for a part) →
        (M, 4, 4) robot-frame poses parsed back from the written text, for
        the checks to verify what will actually run.
    readback_config : path key → one ``PoseConfig`` per readback pose: the
        arm configuration parsed back from the same text.
    readback_track : path key → (M,) the track positions (mm, controller
        reading) parsed back from the same text; empty without a track.
    """

    name: str
    post: str
    files: dict[str, str]
    robot: str = ""
    line_counts: dict[str, int] = field(default_factory=dict)
    readback: dict[str, FloatArray] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)
    readback_config: dict[str, tuple[PoseConfig, ...]] = field(default_factory=dict)
    readback_track: dict[str, FloatArray] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class CheckFailure:
    """One failed check over one stretch of a seam: what, by how much, where.

    check, what : the check and the test that failed (e.g. ``reach``, ``joint_limit``).
    pose_index, s_mm : the worst pose of the stretch and its arc length (mm).
    value, limit : the worst value and the limit it broke, in ``unit``.
    quantity : what was measured, e.g. ``J2``, ``clearance``, ``position``.
    unit : ``deg``, ``mm``, ``deg/s``, ``x`` (a ratio) or empty.
    s_start_mm, s_end_mm : the stretch along the seam (mm); poses : poses in it,
        seam_poses : poses of the whole seam; role : the worst pose's role
        (``approach``, ``bead``, ...); bound : ``upper`` or ``lower`` when ``limit``
        is one end of a range (a joint limit), else empty.
    """

    check: str
    what: str
    seam_id: str = ""
    pose_index: int = -1
    s_mm: float = float("nan")
    value: float = float("nan")
    limit: float = float("nan")
    quantity: str = ""
    unit: str = ""
    s_start_mm: float = float("nan")
    s_end_mm: float = float("nan")
    poses: int = 1
    seam_poses: int = 0
    role: str = ""
    bound: str = ""


@dataclass(frozen=True, slots=True)
class CheckReport:
    """Outcome of one check plugin over all tool paths.

    ``passed`` false makes the scan ``held``. ``metrics`` holds summary
    numbers (worst margins, % reachable); ``series`` optional per-seam arrays
    for plots (e.g. joint trajectories, degrees).
    """

    name: str
    passed: bool
    failures: tuple[CheckFailure, ...] = ()
    metrics: dict[str, float] = field(default_factory=dict)
    series: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class NominalSeam:
    """One design seam as the nominal file gives it, in the *part* frame.

    id : the design's seam id (unique in its file).
    points : (N, 3) float64, mm, part frame, ordered along the seam, N >= 2.
    skin_normals, wall_normals : optional (N, 3) unit vectors pointing into the
        air (out of the skin, out of the stringer's face), part frame.
    line : the file line of the seam's first point (1-based; 0 when unknown).
    kind : optional design seam kind, as the extractor labels found seams
        (``Curve.kind``): ``step`` at a foot-flange edge, ``web`` where a wall stands
        on the skin; None when the file does not say. Breaks symmetries that
        positions and normals alone leave (auto placement).
    wall_mm, flange_mm, height_mm : optional design cross-section at the seam, as
        seen from above (the section's upper envelope, inward across the stringer
        from the seam): the height at the seam, how far inward it stays there
        before rising, the stringer's highest point; NaN when the file does not
        say (``flange_mm`` also when the section does not rise). Auto placement
        compares them with the scan's (a 180° turn puts a toe where a heel was).
    """

    id: str
    points: FloatArray
    skin_normals: FloatArray | None = None
    wall_normals: FloatArray | None = None
    line: int = 0
    kind: SeamKind | None = None
    wall_mm: float = float("nan")
    flange_mm: float = float("nan")
    height_mm: float = float("nan")

    def __post_init__(self) -> None:
        pts = frozen_array(self.points, (None, 3), f"NominalSeam[{self.id}].points")
        if pts.shape[0] < 2:
            raise ValueError(f"NominalSeam[{self.id}]: expected at least 2 points")
        n = pts.shape[0]
        _check_kind(self.kind, f"NominalSeam[{self.id}]")
        object.__setattr__(self, "points", pts)
        for name in ("skin_normals", "wall_normals"):
            arr = _optional(getattr(self, name), (None, 3), f"NominalSeam[{self.id}].{name}", n)
            object.__setattr__(self, name, arr)

    @property
    def length_mm(self) -> float:
        """Length of the polyline, mm."""
        return float(np.linalg.norm(np.diff(self.points, axis=0), axis=1).sum())


@dataclass(frozen=True, slots=True)
class NominalLayout:
    """The design seams of one panel type (a nominal file), part frame, mm.

    file : the file they were read from (absolute path as text).
    seams : in file order, ids unique.
    outline : optional (K, 3) float64, mm, part frame: the skin's edge, a closed
        polygon (last vertex joined to the first), K >= 3; None when the file
        gives none. Auto placement rejects placements that put scanned skin
        beyond it.
    """

    file: str
    seams: tuple[NominalSeam, ...]
    outline: FloatArray | None = None

    def __post_init__(self) -> None:
        ids = [s.id for s in self.seams]
        if len(set(ids)) != len(ids):
            raise ValueError(f"NominalLayout[{self.file}]: duplicate seam ids")
        object.__setattr__(self, "seams", tuple(self.seams))
        if self.outline is not None:
            arr = frozen_array(self.outline, (None, 3), f"NominalLayout[{self.file}].outline")
            if arr.shape[0] < 3:
                raise ValueError(f"NominalLayout[{self.file}].outline: expected at least 3 points")
            object.__setattr__(self, "outline", arr)

    @property
    def has_sections(self) -> bool:
        """True when some seam gives a cross-section number."""
        return any(np.isfinite([s.wall_mm, s.flange_mm, s.height_mm]).any() for s in self.seams)

    @property
    def has_normals(self) -> bool:
        """True when every seam gives both skin and wall normals."""
        return all(s.skin_normals is not None and s.wall_normals is not None for s in self.seams)


@dataclass(frozen=True, slots=True)
class NominalSeamReport:
    """How one design seam was found in the scan (after placing the design).

    id : the nominal seam id.
    found : ids of the found seams (``Curve.seam_id``) assigned to it.
    coverage : fraction of ``length_mm`` covered by the assigned found seams
        within ``match_mm`` (NaN when the design could not be placed).
    deviation_mean_mm, deviation_max_mm : distance of the assigned found seams
        from the placed nominal polyline, length-weighted mean and max over the
        covered stretches (NaN when nothing is covered).
    length_mm : length of the nominal polyline.
    s_mm : (M,) stations along the nominal seam, at most 5 mm apart, first 0, last
        ``length_mm``.
    points : (M, 3) the nominal seam at ``s_mm``, placed into the scan frame
        (``tracker_from_part``); (0, 3) when the design could not be placed.
    deviation_along_mm : (M,) the found seam's distance from the nominal one at
        ``s_mm`` (NaN where uncovered); for a deviation-along-seam plot.
    second_look : set when the seam was found by a second, guided search.
    covered_s_mm : (K, 2) the covered stretches [start, end] along the nominal seam.
    """

    id: str
    found: tuple[str, ...]
    coverage: float
    deviation_mean_mm: float
    deviation_max_mm: float
    length_mm: float
    s_mm: FloatArray
    points: FloatArray
    deviation_along_mm: FloatArray
    second_look: bool = False
    covered_s_mm: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))

    def __post_init__(self) -> None:
        s = frozen_array(self.s_mm, (None,), f"NominalSeamReport[{self.id}].s_mm")
        object.__setattr__(self, "s_mm", s)
        object.__setattr__(self, "found", tuple(self.found))
        pts = frozen_array(np.reshape(self.points, (-1, 3)), (None, 3), "points")
        if pts.shape[0] not in (0, s.shape[0]):
            raise ValueError(f"NominalSeamReport[{self.id}].points: expected {s.shape[0]} rows")
        object.__setattr__(self, "points", pts)
        dev = frozen_array(self.deviation_along_mm, (s.shape[0],), "deviation_along_mm")
        object.__setattr__(self, "deviation_along_mm", dev)
        runs = frozen_array(np.reshape(self.covered_s_mm, (-1, 2)), (None, 2), "covered_s_mm")
        object.__setattr__(self, "covered_s_mm", runs)


@dataclass(frozen=True, slots=True)
class ExpectedSeam:
    """Where a missing or partly found design seam should be, for a second search.

    id : the nominal seam id.
    points : (M, 3) the placed nominal polyline, scan frame, mm, at most 1 mm apart.
    s_mm : (M,) arc length of ``points`` along the nominal seam.
    uncovered_s_mm : (G, 2) the [start, end] stretches of ``s_mm`` no found seam covers.
    skin_normals, wall_normals : optional (M, 3) design normals (into the air), scan frame.
    """

    id: str
    points: FloatArray
    s_mm: FloatArray
    uncovered_s_mm: FloatArray
    skin_normals: FloatArray | None = None
    wall_normals: FloatArray | None = None

    def __post_init__(self) -> None:
        pts = frozen_array(self.points, (None, 3), f"ExpectedSeam[{self.id}].points")
        n = pts.shape[0]
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "s_mm", frozen_array(self.s_mm, (n,), "ExpectedSeam.s_mm"))
        gaps = frozen_array(np.reshape(self.uncovered_s_mm, (-1, 2)), (None, 2), "uncovered_s_mm")
        object.__setattr__(self, "uncovered_s_mm", gaps)
        for name in ("skin_normals", "wall_normals"):
            arr = _optional(getattr(self, name), (None, 3), f"ExpectedSeam[{self.id}].{name}", n)
            object.__setattr__(self, name, arr)


@dataclass(frozen=True, slots=True)
class NominalReport:
    """The design compared with the found seams: placement, per-seam coverage, verdict.

    file : the nominal file (absolute path as text).
    registration : ``"given"`` (a fixture placement: the recipe's file or the
        cell's) or ``"auto"`` (registered from the found seams).
    tracker_from_part : (4, 4) rigid, mm, maps part-frame coordinates into the
        scan frame; None when the automatic placement was refused.
    registration_rms_mm : RMS distance of the matched found seam samples from the
        placed nominal seams (NaN without a placement).
    seams : one report per nominal seam, in file order.
    missing : nominal ids whose coverage is below ``min_coverage``.
    unexpected : found seam ids assigned to no nominal seam.
    assignment : found seam id → nominal seam id.
    reasons : hold reasons in plain words (empty: the design is accounted for).
    expected : missing or partly covered seams' placed polylines and gaps.
    metrics : numbers about the placement (hypotheses tried, runner-up score, time).
    placement : where ``tracker_from_part`` came from: ``"recipe"`` (its file),
        ``"cell"`` (the cell's ``calibration.tracker_from_part``) or ``"auto"``
        (``gluekit.calibration.fixture_placement``); None when the plugin does not say.
    """

    file: str
    registration: Literal["given", "auto"]
    tracker_from_part: FloatArray | None
    registration_rms_mm: float
    seams: tuple[NominalSeamReport, ...]
    missing: tuple[str, ...] = ()
    unexpected: tuple[str, ...] = ()
    assignment: dict[str, str] = field(default_factory=dict)
    reasons: tuple[str, ...] = ()
    expected: tuple[ExpectedSeam, ...] = ()
    metrics: dict[str, float] = field(default_factory=dict)
    placement: Literal["recipe", "cell", "auto"] | None = None

    def __post_init__(self) -> None:
        if self.tracker_from_part is not None:
            arr = frozen_array(self.tracker_from_part, (4, 4), "NominalReport.tracker_from_part")
            object.__setattr__(self, "tracker_from_part", arr)
        for name in ("seams", "missing", "unexpected", "reasons", "expected"):
            object.__setattr__(self, name, tuple(getattr(self, name)))

    @property
    def held(self) -> bool:
        """True when any reason makes the scan ``held``."""
        return bool(self.reasons)


# --- Bead inspection (``inspect`` plugins, ``gluekit.inspection``) ---------------------

DefectKind = Literal["gap", "thin", "excess", "offset"]


@dataclass(frozen=True, slots=True)
class InspectionJob:
    """What an ``inspect`` plugin measures: the after-scan against the plan.

    after : the sealed panel's scan (``frame`` "scan": the tracker frame the plan's
        scan was taken in, unless the panel moved).
    before : the plan's own scan (bare panel, plan frame), or None: inspect against
        the plan's fitted faces.
    curves : the plan's fitted seams (plan frame), rebuilt from result.json.
    planned_area_mm2 : seam id → bead cross-section the process stage planned
        (πr², mm²); seams without one are measured but their area is not judged
        against a plan.
    planned_volume_ml : seam id → the process stage's volume (πr²·length), ml.
    """

    after: Cloud
    curves: tuple[Curve, ...]
    before: Cloud | None = None
    planned_area_mm2: dict[str, float] = field(default_factory=dict)
    planned_volume_ml: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class Registration:
    """How the after-scan sits on the plan's panel.

    moved : the after-scan was moved onto the plan (ICP) before measuring.
    rms_mm : point-to-surface RMS of the after-scan's points away from the beads
        (after the move, if any).
    overlap : fraction of those points within ``max_distance_mm`` of the reference.
    plan_from_after : (4, 4) rigid transform applied to the after-scan (identity
        when not moved), mm.
    reference : ``"before"`` (the plan's scan) or ``"faces"`` (the plan's faces).
    points : after-scan points the residual was computed on.
    """

    moved: bool
    rms_mm: float
    overlap: float
    plan_from_after: FloatArray
    reference: str
    points: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "plan_from_after", frozen_array(self.plan_from_after, (4, 4), "plan_from_after")
        )


@dataclass(frozen=True, slots=True)
class BeadStations:
    """Measurements at stations along one planned seam (plan frame, mm).

    s_mm : (M,) arc length along the plan's curve from u = 0, ≤ 1 mm apart.
    xyz : (M, 3) the curve (the corner) at each station.
    observed : (M,) bool, the after-scan covers the station's cross-section.
    present : (M,) bool, a bead was found (False where not observed).
    skin_leg_mm, wall_leg_mm, area_mm2, offset_mm, throat_mm : (M,) float64, NaN
        where not observed; throat NaN where undefined (bead off the corner or the
        wall). Definitions: docs/inspection.md.
    """

    s_mm: FloatArray
    xyz: FloatArray
    observed: NDArray[np.bool_]
    present: NDArray[np.bool_]
    skin_leg_mm: FloatArray
    wall_leg_mm: FloatArray
    area_mm2: FloatArray
    offset_mm: FloatArray
    throat_mm: FloatArray

    def __post_init__(self) -> None:
        s = frozen_array(self.s_mm, (None,), "BeadStations.s_mm")
        m = s.shape[0]
        object.__setattr__(self, "s_mm", s)
        object.__setattr__(self, "xyz", frozen_array(self.xyz, (m, 3), "BeadStations.xyz"))
        for name in ("observed", "present"):
            arr = np.array(getattr(self, name), dtype=bool)
            if arr.shape != (m,):
                raise ValueError(f"BeadStations.{name}: expected shape ({m},), got {arr.shape}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        for name in ("skin_leg_mm", "wall_leg_mm", "area_mm2", "offset_mm", "throat_mm"):
            object.__setattr__(
                self, name, frozen_array(getattr(self, name), (m,), f"BeadStations.{name}")
            )

    def __len__(self) -> int:
        return int(self.s_mm.shape[0])


@dataclass(frozen=True, slots=True)
class Defect:
    """A stretch of one seam's bead outside the tolerances (plan frame, mm).

    kind : gap (no bead), thin (too little), excess (too much), offset (off the corner).
    s0_mm, s1_mm : its ends, arc length along the plan's curve.
    start_xyz, end_xyz : (3,) the corner at ``s0_mm`` and ``s1_mm``.
    worst : gap → its length (mm); thin → least area, excess → largest area (mm²);
        offset → largest offset (mm). ``worst_of`` names the quantity.
    limit : the tolerance it breaks, in the unit of ``worst`` (gap: ``max_gap_mm``).
    """

    kind: DefectKind
    seam_id: str
    s0_mm: float
    s1_mm: float
    start_xyz: FloatArray
    end_xyz: FloatArray
    worst: float
    worst_of: str
    limit: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "start_xyz", frozen_array(self.start_xyz, (3,), "start_xyz"))
        object.__setattr__(self, "end_xyz", frozen_array(self.end_xyz, (3,), "end_xyz"))

    @property
    def length_mm(self) -> float:
        """Length of the stretch, mm."""
        return float(self.s1_mm - self.s0_mm)


@dataclass(frozen=True, slots=True)
class SeamInspection:
    """One planned seam's bead as inspected.

    verdict : ``pass`` or ``rework`` (any defect).
    unseen_mm : (U, 2) stretches [s0, s1] the after-scan does not cover.
    volume_ml : sealant measured along the seam (∫ area ds over present stations).
    planned_area_mm2, planned_volume_ml : the process stage's plan (NaN: none).
    limits : the tolerances judged against (name → value, mm / mm²).
    """

    seam_id: str
    stations: BeadStations
    defects: tuple[Defect, ...]
    verdict: Literal["pass", "rework"]
    volume_ml: float
    planned_area_mm2: float = float("nan")
    planned_volume_ml: float = float("nan")
    unseen_mm: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    limits: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        unseen = frozen_array(np.reshape(self.unseen_mm, (-1, 2)), (None, 2), "unseen_mm")
        object.__setattr__(self, "unseen_mm", unseen)


@dataclass(frozen=True, slots=True)
class Inspection:
    """An ``inspect`` plugin's outcome: registration and every seam's measurements.

    reasons : why the inspection could not judge all of the beads (empty: it
        could), e.g. a stretch the after-scan does not cover.
    rework_overlap_mm : how far a rework stretch extends past each defect's ends.
    timings_s : wall time per step of the plugin, s.
    """

    registration: Registration
    seams: tuple[SeamInspection, ...]
    reasons: tuple[str, ...] = ()
    rework_overlap_mm: float = 10.0
    timings_s: dict[str, float] = field(default_factory=dict)
