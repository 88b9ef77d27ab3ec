"""The depth camera with skeleton tracking (D435i-class, 32 joints at 30 Hz), and its faults.

Frame n is captured at ``origin + n / rate_hz`` and delivered ``latency_s`` later; between
deliveries the last delivered frame stays. A frame holds the body nearest the robot base in
``joints_m`` / ``valid`` (Azure Kinect joint order, cell frame) and any other tracked bodies in
``other_bodies``. A joint is valid when the camera sees it: inside the horizontal and vertical
field of view and between ``min_range_m`` and ``max_range_m``; invalid joints are NaN. Each
coordinate gets Gaussian noise, ``noise_m`` at 2 m and growing with the square of the
distance (stereo depth error); a frame is lost with ``dropout_probability``. There is no
occlusion. Randomness of frame n comes from ``numpy.random.default_rng([seed, 100, n])``, so
the camera is a pure function of time, the world and its fault plan.

Faults: ``camera_dropout`` and ``camera_frozen`` keep the last frame delivered before they
began (it ages); ``camera_nan`` delivers frames whose joints are all NaN but flagged valid (a
corrupted frame); ``camera_latency`` delivers the frames captured meanwhile ``latency_s`` after
capture, so they arrive late and nothing new arrives until then.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Sequence

import numpy as np

from plc_runtime.config.cell import CameraConfig
from plc_runtime.config.faults import FaultWindow, by_kind
from plc_runtime.image import BoolArray, FloatArray, SkeletonFrame
from plc_runtime.io.held import Held
from plc_runtime.io.world import World

CAMERA_DEVICE = 100  # the camera's number in the seed sequence (scanners are 0, 1, ...)
NOISE_REFERENCE_M = 2.0


def _camera_rotation(yaw_rad: float, pitch_rad: float) -> FloatArray:
    """Columns: the camera's forward, left and up axes in the cell frame (pitch > 0 looks down)."""
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    forward = np.array([cy * cp, sy * cp, -sp])
    left = np.array([-sy, cy, 0.0])
    up = np.cross(forward, left)
    return np.column_stack([forward, left, up])


class DepthCamera:
    """Skeleton frames as a function of time: ``frame(t)`` (None before the first delivery)."""

    def __init__(
        self,
        cfg: CameraConfig,
        world: World,
        robot_xy: tuple[float, float],
        faults: Sequence[FaultWindow] = (),
        seed: int = 0,
    ):
        self.cfg = cfg
        self.world = world
        self.robot_xy = robot_xy
        self.seed = seed
        self.period_s = 1.0 / cfg.rate_hz
        rng = np.random.default_rng([seed, CAMERA_DEVICE])
        self.origin_s = float(rng.uniform(0.0, self.period_s))
        mount = cfg.mount
        self.position = np.array([mount.x_m, mount.y_m, mount.z_m])
        self.rotation = _camera_rotation(mount.yaw_rad, mount.pitch_rad)
        self._tan_h = math.tan(math.radians(cfg.horizontal_fov_deg) / 2.0)
        self._tan_v = math.tan(math.radians(cfg.vertical_fov_deg) / 2.0)
        self.faults = list(faults)
        self._by_kind = by_kind(self.faults)
        self._frames: OrderedDict[int, SkeletonFrame] = OrderedDict()
        self._held: Held[SkeletonFrame | None] = Held(None)

    def capture_s(self, n: int) -> float:
        return self.origin_s + n * self.period_s

    def _latest_captured_by(self, t_s: float) -> int:
        return math.floor((t_s - self.origin_s) / self.period_s + 1e-9)

    def dropped(self, n: int) -> bool:
        p = self.cfg.dropout_probability
        return p > 0.0 and float(np.random.default_rng([self.seed, CAMERA_DEVICE, n, 0]).random()) < p

    def _in_window(self, kind: str, t_s: float) -> FaultWindow | None:
        return next((w for w in self._by_kind.get(kind, ()) if w.active(t_s)), None)

    def delivered(self, t_s: float) -> int | None:
        """The number of the newest frame delivered by ``t_s`` (None: none yet)."""
        for kind in ("camera_dropout", "camera_frozen"):
            w = self._in_window(kind, t_s)
            if w is not None:
                return self.delivered(w.start_s - 1e-9)
        latency = self._by_kind.get("camera_latency", ())
        best: int | None = None
        # frames at normal latency, newest first, skipping those in a latency window or lost
        n = self._latest_captured_by(t_s - self.cfg.latency_s)
        for _ in range(10_000):
            if n < 0:
                break
            capture = self.capture_s(n)
            if not any(w.active(capture) for w in latency) and not self.dropped(n):
                best = n
                break
            n -= 1
        for w in latency:  # frames captured in a latency window arrive late
            n = min(
                self._latest_captured_by(t_s - w.config.latency_s), self._latest_captured_by(w.end_s - 1e-9)
            )
            while n >= 0 and self.capture_s(n) >= w.start_s:
                if not self.dropped(n):
                    best = n if best is None else max(best, n)
                    break
                n -= 1
        return best

    def visible(self, joints_m: FloatArray) -> BoolArray:
        """Which joints the camera sees (field of view and range)."""
        local = (joints_m - self.position) @ self.rotation  # forward, left, up
        forward = local[:, 0]
        distance = np.linalg.norm(local, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            inside = (
                (forward > 1e-6)
                & (np.abs(local[:, 1]) <= forward * self._tan_h)
                & (np.abs(local[:, 2]) <= forward * self._tan_v)
            )
        result: BoolArray = inside & (distance >= self.cfg.min_range_m) & (distance <= self.cfg.max_range_m)
        return result

    def _observe(self, joints_m: FloatArray, rng: np.random.Generator) -> tuple[FloatArray, BoolArray]:
        valid = self.visible(joints_m)
        distance = np.linalg.norm(joints_m - self.position, axis=1)
        sigma = self.cfg.noise_m * (distance / NOISE_REFERENCE_M) ** 2
        noisy: FloatArray = joints_m + rng.standard_normal(joints_m.shape) * sigma[:, None]
        noisy[~valid] = np.nan
        return noisy, valid

    def build(self, n: int) -> SkeletonFrame:
        """Frame n as captured (cached)."""
        cached = self._frames.get(n)
        if cached is not None:
            return cached
        capture = self.capture_s(n)
        rng = np.random.default_rng([self.seed, CAMERA_DEVICE, n, 1])
        rx, ry = self.robot_xy
        bodies = sorted(self.world.bodies(capture), key=lambda b: math.hypot(b[1].x_m - rx, b[1].y_m - ry))
        observed = [self._observe(joints, rng) for _, _, joints in bodies]
        seen = [o for o in observed if o[1].any()]
        if seen:
            joints, valid = seen[0]
        else:
            joints, valid = np.full((32, 3), np.nan), np.zeros(32, dtype=bool)
        if self._in_window("camera_nan", capture) is not None:
            joints, valid = np.full((32, 3), np.nan), np.ones(32, dtype=bool)
        frame = SkeletonFrame(
            frame=n, capture_t_s=capture, joints_m=joints, valid=valid, other_bodies=tuple(seen[1:])
        )
        self._frames[n] = frame
        if len(self._frames) > 8:
            self._frames.popitem(last=False)
        return frame

    def frame(self, t_s: float) -> SkeletonFrame | None:
        if not self.cfg.enabled:
            return None
        if self._held.covers(t_s):
            return self._held.value
        n = self.delivered(t_s)
        return self._held.hold(None if n is None else self.build(n), t_s, self._next_change(t_s))

    def _next_change(self, t_s: float) -> float:
        """No newer frame can arrive before this time: the next instant on any delivery grid (normal
        latency, or a latency fault's), or a fault boundary. Lost frames only make changes rarer."""
        candidates = [b for w in self.faults for b in (w.start_s, w.end_s) if b > t_s]
        latencies = (
            self.cfg.latency_s,
            *(w.config.latency_s for w in self._by_kind.get("camera_latency", ())),
        )
        for latency in latencies:
            candidates.append(self.capture_s(self._latest_captured_by(t_s - latency) + 1) + latency)
        return min(candidates)
