"""The secondary speed loop (docs/safety.md): from the depth camera's skeleton to a bound on the fraction.

Owns the camera's distance d (the closest pair between the arm's capsules, every link, the tool
and the payload, and the valid joints as spheres: logic/capsules.py), its
freshness and validity (docs/safety.md), k_s(d), the cap, the ISO/TS 15066 speed bound with the
camera's own intrusion distance, and the measured approach speed of the person. The camera is
the non-safety channel: its bound can only lower the fraction, never raise it.

Reaction time of this loop (the T_r of its S_p): a person moves just after a capture, so the
next frame shows it one frame period later, delivered ``latency_s`` after that; the scan sees it
within 2 periods, RTDE within 1 period, then the robot reacts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from plc_runtime.config.cell import CellConfig
from plc_runtime.image import FloatArray, RobotGeometry, SkeletonFrame
from plc_runtime.logic import capsules as arm
from plc_runtime.logic import kernels
from plc_runtime.logic.capsules import PLAUSIBLE_M, Capsules
from plc_runtime.logic.distances import SeparationModel, approach_speed_mps
from plc_runtime.logic.stopping import ZONE_STOP_CATEGORY, StoppingTable

JOINTS = 32


class CameraView(Enum):
    DISABLED = "disabled"  # no camera in the cell: no bound
    NOBODY = "nobody"  # a fresh, valid frame with no valid joint: no bound
    PERSON = "person"  # a fresh, valid frame with a person: d, k_s and the bounds apply
    STARTING = "starting"  # power-up: no frame yet, and none can be due yet
    STALE = "stale"  # no frame for longer than the age limit, or the newest is too old
    INVALID = "invalid"  # NaN coordinates, too few joints, a malformed frame


@dataclass(frozen=True, slots=True)
class CameraResult:
    view: CameraView
    fraction_bound: float  # 1.0 = no bound
    cause: str  # what sets the bound ("" if none)
    closest_m: float  # inf when unknown or nobody
    k_s: float
    human_speed_mps: float


def _checked_body(
    joints: object, valid: object
) -> tuple[FloatArray, np.ndarray, FloatArray, FloatArray | None] | None:
    """(joints, valid mask, the valid joints, the joints with the invalid ones zeroed or None) of one
    tracked body if well formed and its valid joints plausible (finite, within PLAUSIBLE_M)."""
    if not isinstance(joints, np.ndarray) or not isinstance(valid, np.ndarray):
        return None
    if joints.shape != (JOINTS, 3) or valid.shape != (JOINTS,):
        return None
    compiled = kernels.loaded()
    if compiled is not None and kernels.fits(joints, valid) and valid.dtype == np.bool_:
        used, clean = np.empty((JOINTS, 3)), np.empty((JOINTS, 3))
        count = compiled.body(joints, valid, PLAUSIBLE_M, used, clean)
        return None if count < 0 else (joints, valid, used[:count], clean)
    mask = valid.astype(bool)
    used = joints[mask]
    if used.size:
        low_m, high_m = arm.extent(used)
        if not (low_m > -PLAUSIBLE_M and high_m < PLAUSIBLE_M):  # NaN, infinite or absurd
            return None
    return joints, mask, used, None


def robot_points_of(geometry: RobotGeometry | None) -> FloatArray | None:
    """The (3, 3) robot points (TCP, wrist, elbow) if they are usable, else None."""
    if geometry is None or not arm.plausible(geometry.points_m, (3, 3)):
        return None
    return geometry.points_m


class CameraStage:
    """Per-scan camera bound; keeps the last frame and the last measured approach speed."""

    def __init__(self, cfg: CellConfig, stopping: StoppingTable | None = None):
        camera = cfg.camera
        self.enabled = camera.enabled
        self.warning_m = camera.warning_distance_m
        self.hysteresis_m = camera.hysteresis_m
        self._inside = False  # inside the warning distance (left only at warning + hysteresis)
        self._bound_of: tuple[float, float, float] = (math.nan, math.nan, 1.0)  # (d, v_h, bound) memo
        self.stop_m = camera.stop_distance_m
        self.joint_radius_m = camera.joint_radius_m
        self.cap = camera.cap
        self.collaborative = cfg.speeds.warning_fraction
        self.full_mps = cfg.speeds.full_tcp_mps
        self.max_age_s = camera.max_frame_age_s
        self.future_tolerance_s = cfg.scan.period_s
        self.min_joints = camera.min_valid_joints
        self.measured = camera.measured_human_speed
        self.human_speed_mps = camera.human_speed_mps
        self.speed_floor_mps = camera.human_speed_floor_mps
        self.stale_bound = self.collaborative if camera.stale_action == "cap" else 0.0
        # mode autonomous (docs/safety.md): nobody belongs in the cell, any detection stops the robot
        self.stop_on_detection = cfg.cell.mode == "autonomous"
        self.separation = SeparationModel(
            t_r_s=reaction_time_s(cfg),
            full_speed_mps=self.full_mps,
            full_stopping_s=cfg.robot.stopping_time_s,
            c_m=camera.intrusion_m,  # the camera's own intrusion distance, not the scanner's 1.04 m
            z_m=camera.position_uncertainty_m + cfg.safety.robot_position_uncertainty_m,
            model=camera.stopping_model,
            rows=separation_rows(stopping),
        )
        base = cfg.robot.base
        self.base_xy = np.array([base.x_m, base.y_m])
        self.envelope_m = envelope_surface_m(cfg) + camera.joint_radius_m
        self._frame: SkeletonFrame | None = None
        self._mask: np.ndarray | None = None  # valid joints of _frame (None: malformed or NaN)
        self._clean: FloatArray | None = None  # its joints with the invalid ones zeroed
        self._measured_mps: float | None = None
        self._usable: FloatArray | None = None  # the valid joints of _frame, None if it is invalid
        self._columns: FloatArray | None = None  # _usable as (3, J, 1) for the capsule distance
        # the closest pair for _closest: compiled when numba is there (loaded now, not in a scan)
        self._pairs = arm.ClosestPair(compiled=camera.enabled)
        # the largest safe speed's arguments for the compiled bisection (logic/kernels.py)
        self._separation_args = (
            self.separation.numbers,
            np.array(self.separation.rows, dtype=float).reshape(-1, 3),
        )
        self._count = -1  # valid joints in _frame (-1: malformed)
        self._pending_speed: tuple[SkeletonFrame | None, np.ndarray | None, FloatArray | None] | None = None
        self._closest_of: tuple[FloatArray | None, Capsules | None, float] = (None, None, math.inf)
        self._start_t_s: float | None = None
        # The bound of the last fresh, valid frame: a stale or invalid frame caps at V_c but never
        # above it (docs/safety.md: stale input never raises the fraction).
        self._held_bound = 1.0

    def separation_m(self, fraction: float, human_speed_mps: float) -> float:
        """S_p the camera loop requires at this fraction of full speed."""
        return self.separation.separation_m(fraction * self.full_mps, human_speed_mps)

    def joint_distances_m(self, joints: FloatArray, capsules: Capsules | None) -> FloatArray:
        """Distance of each joint (a sphere of ``camera.joint_radius_m``) to the nearest of the robot's
        capsules, or to the reach envelope when the robot is unknown: max(0, horizontal distance to
        the base axis - ``envelope_surface_m`` - the joint's radius)."""
        if capsules is not None:
            return arm.joint_distances_m(joints, capsules, self.joint_radius_m)
        horizontal = joints[:, :2] - self.base_xy
        radial: FloatArray = np.sqrt(np.einsum("jk,jk->j", horizontal, horizontal))
        return np.maximum(0.0, radial - self.envelope_m)

    def closest_m(self, joints: FloatArray, capsules: Capsules | None) -> float:
        """The smallest of ``joint_distances_m`` (the scan's hot path: plain ufunc reductions)."""
        if capsules is not None:
            return arm.closest_m(arm.columns_of(joints), capsules, self.joint_radius_m)
        horizontal = joints[:, :2] - self.base_xy
        squared = np.add.reduce(horizontal * horizontal, 1)
        return max(0.0, math.sqrt(float(np.minimum.reduce(squared, None))) - self.envelope_m)

    def _closest(self, usable: FloatArray, capsules: Capsules | None) -> float:
        """``closest_m`` of the frame's usable joints, from their columns built once per frame."""
        if capsules is not None and self._columns is not None:
            return self._pairs.closest_m(self._columns, capsules, self.joint_radius_m)
        return self.closest_m(usable, capsules)

    def _take(self, skeleton: SkeletonFrame) -> None:
        """A frame object not seen before: check it once (frames come at 30 Hz, scans at 500 Hz).

        Every tracked body counts for the distance; one malformed body, or one with some but
        too few valid joints, makes the whole frame invalid. The approach speed is measured on
        frames with one person only (which body is which from frame to frame is not known)."""
        newer = self._frame is None or skeleton.capture_t_s > self._frame.capture_t_s
        previous = (self._frame, self._mask, self._clean)
        self._frame = skeleton
        first = _checked_body(skeleton.joints_m, skeleton.valid)
        bodies = [first]
        others = skeleton.other_bodies if isinstance(skeleton.other_bodies, tuple) else (None,)
        bodies += [
            _checked_body(*body) if isinstance(body, tuple) and len(body) == 2 else None for body in others
        ]
        counts = [-1 if body is None else len(body[2]) for body in bodies]
        if first is None or any(count < 0 or 0 < count < self.min_joints for count in counts):
            self._mask = self._clean = self._usable = self._columns = None
            self._count = -1
            return
        joints, mask, used, clean = first
        self._mask = mask
        # invalid joints zeroed: no NaN arithmetic (only the approach speed reads them)
        if clean is None and self.measured:
            clean = np.where(mask[:, None], joints, 0.0)
        self._clean = clean
        parts = [body[2] for body in bodies if body is not None]
        self._usable = np.ascontiguousarray(np.concatenate(parts)) if len(parts) > 1 else used
        self._columns = arm.columns_of(self._usable)
        self._count = sum(counts)
        if sum(count > 0 for count in counts) > 1:
            self._measured_mps = None  # several people: use the default speed
            self._mask = None  # and do not pair this frame with the next one
        elif newer and self.measured:
            # measured in the next scan: spreads a new frame's work over two scans (2 ms on 33 ms)
            self._pending_speed = previous

    def _update_speed(
        self,
        previous: tuple[SkeletonFrame | None, np.ndarray | None, FloatArray | None],
        capsules: Capsules | None,
    ) -> None:
        """Approach speed of the person towards the robot from the last two frames: the largest
        decrease of distance among the joints valid in both and inside the warning distance, both
        frames measured against today's robot capsules so that only the person's motion counts."""
        frame_before, mask_before, clean_before = previous
        if frame_before is None or mask_before is None or clean_before is None:
            return
        if self._frame is None or self._mask is None or self._clean is None:
            return
        dt_s = self._frame.capture_t_s - frame_before.capture_t_s
        if not dt_s > 0.0:
            return
        compiled = self._pairs.kernels
        if (
            compiled is not None
            and capsules is not None
            and len(capsules)
            and kernels.fits(self._clean, clean_before)
        ):
            largest = compiled.approach(
                self._clean,
                clean_before,
                self._mask & mask_before,
                capsules.segments_m,
                capsules.radius_m,
                float(self.joint_radius_m),
                float(self.warning_m),
            )
            self._measured_mps = float(largest / dt_s) if largest > -math.inf else 0.0
            return
        distances = self.joint_distances_m(np.concatenate((self._clean, clean_before)), capsules)
        d_now, d_before = distances[:JOINTS], distances[JOINTS:]
        near = self._mask & mask_before & (d_now < self.warning_m)
        self._measured_mps = float((d_before - d_now)[near].max() / dt_s) if near.any() else 0.0

    def __call__(self, t_s: float, skeleton: SkeletonFrame | None, capsules: Capsules | None) -> CameraResult:
        """The camera's bound this scan; ``capsules`` are the robot's (``capsules_of``) or None (unknown)."""
        if not self.enabled:
            return CameraResult(CameraView.DISABLED, 1.0, "", math.inf, 1.0, self.human_speed_mps)
        if self._pending_speed is not None:
            self._update_speed(self._pending_speed, capsules)
            self._pending_speed = None
        if skeleton is not None and skeleton is not self._frame:
            self._take(skeleton)
        human_mps = self.human_speed_mps
        if self.measured and self._measured_mps is not None:
            human_mps = max(self.speed_floor_mps, self._measured_mps)
        frame = self._frame
        if self._start_t_s is None:
            self._start_t_s = t_s
        if frame is None:
            if t_s - self._start_t_s <= self.max_age_s:
                # power-up: no frame can be due yet (a frame's age counts from the program's start)
                return CameraResult(CameraView.STARTING, 1.0, "", math.inf, 1.0, human_mps)
            return self._unusable(CameraView.STALE, human_mps)
        age_s = t_s - frame.capture_t_s
        if not -self.future_tolerance_s <= age_s <= self.max_age_s:  # also False for NaN
            return self._unusable(CameraView.STALE, human_mps)
        count = self._count
        if count == 0:
            self._held_bound = 1.0
            return CameraResult(CameraView.NOBODY, 1.0, "", math.inf, 1.0, human_mps)
        if self._usable is None or count < self.min_joints:
            return self._unusable(CameraView.INVALID, human_mps)
        if self._usable is not self._closest_of[0] or capsules is not self._closest_of[1]:
            self._closest_of = (self._usable, capsules, self._closest(self._usable, capsules))
        measured = self.measured and self._measured_mps is not None
        result = self._bound(self._closest_of[2], human_mps, measured)
        self._held_bound = result.fraction_bound
        return result

    def _unusable(self, view: CameraView, human_mps: float) -> CameraResult:
        """A stale or invalid frame: at most V_c (or 0), and never more than the last fresh bound."""
        cause = "camera.stale" if view is CameraView.STALE else "camera.invalid"
        return CameraResult(view, min(self.stale_bound, self._held_bound), cause, math.inf, 1.0, human_mps)

    def _bound(self, closest_m: float, human_mps: float, measured: bool = False) -> CameraResult:
        k_s = min(1.0, max(0.0, (closest_m - self.stop_m) / (self.warning_m - self.stop_m)))
        bound, cause = 1.0, ""
        # hysteresis (docs/safety.md): in below the warning distance, out only at warning + band
        if closest_m < self.warning_m:
            self._inside = True
        elif closest_m >= self.warning_m + self.hysteresis_m:
            self._inside = False
        if self._inside and self.stop_on_detection:
            return CameraResult(CameraView.PERSON, 0.0, "camera.detection", closest_m, k_s, human_mps)
        if self._inside:
            bound, cause = self.collaborative * k_s, "camera.k_s"
            if self.cap < bound:
                bound, cause = self.cap, "camera.cap"
        if not measured:  # the default speed: 2.0 m/s within 500 mm (ISO 13855); a measured one is kept
            human_mps = approach_speed_mps(closest_m, human_mps)
        separation_bound = self._separation_bound(closest_m, human_mps)
        if separation_bound < bound:
            bound, cause = separation_bound, "camera.separation"
        return CameraResult(CameraView.PERSON, bound, cause, closest_m, k_s, human_mps)

    def _separation_bound(self, closest_m: float, human_mps: float) -> float:
        """min(1, the largest safe speed / full speed), kept while d and v_h stay the same (a frame
        lasts about 16 scans; with a measured table the speed is found by bisection)."""
        last_m, last_mps, last_bound = self._bound_of
        if closest_m == last_m and human_mps == last_mps:
            return last_bound
        compiled = self._pairs.kernels
        if compiled is not None:
            largest_mps = compiled.largest_safe(closest_m, human_mps, *self._separation_args)
        else:
            largest_mps = self.separation.largest_safe_speed_mps(closest_m, human_mps)
        bound = min(1.0, largest_mps / self.full_mps)
        self._bound_of = (closest_m, human_mps, bound)
        return bound


def envelope_surface_m(cfg: CellConfig) -> float:
    """How far from the base axis the arm's surface can reach: reach + tool, plus the larger of the
    tool's and the payload's radius (the capsules at the TCP)."""
    robot = cfg.robot
    return robot.reach_m + robot.tool_length_m + max(robot.tool_radius_m, robot.payload_radius_m)


def separation_rows(stopping: StoppingTable | None) -> tuple[tuple[float, float, float], ...]:
    """The zone stop's rows of the stopping table as ``SeparationModel`` takes them."""
    if stopping is None:
        return ()
    return tuple((row.speed_mps, row.time_s, row.distance_m) for row in stopping.of(ZONE_STOP_CATEGORY))


def reaction_time_s(cfg: CellConfig) -> float:
    """T_r of the camera loop: frame period + latency + 2 scans + 1 RTDE period + robot reaction."""
    return (
        1.0 / cfg.camera.rate_hz
        + cfg.camera.latency_s
        + 2.0 * cfg.scan.period_s
        + 1.0 / cfg.rtde.base_rate_hz
        + cfg.robot.reaction_time_s
    )
