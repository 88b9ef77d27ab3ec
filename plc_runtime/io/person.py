"""A person in the cell: their script (timeline or waypoints), behaviour, and pose at any time.

``Person.pose(t)`` is a pure function of time: the script and the behaviour's seeded choices
are compiled once into a list of motion segments (walk, stand, reach), so every device that
looks at the person is a pure function of time too and a run is reproducible.

Scripts: a ``timeline`` of steps (``walk`` to a point, ``stand``, ``work`` at a station reaching
over the table every n seconds, ``reach`` once, ``leave``), or the walking skeleton's
``waypoints`` (walk to each point at its speed, stand ``dwell_s`` there). An event-driven person
(the KPI workflow's operator) is replanned during the run (``Person.replan``): only times nobody
has asked about yet change, so the devices stay pure functions of time. Behaviours after
ARIAC's human operator (NIST ARIAC 2023): ``indifferent`` keeps to its script; ``antagonistic``
now and then walks towards the robot, lingers and walks back; ``helpful`` keeps its distance
from the robot (points of its script that come closer are pulled back) and now and then stops
to give way. The robot is its base position: persons do not see the robot move, so they stay
pure functions of time.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from plc_runtime.config.person import BehaviourConfig, PersonConfig, StepConfig, WorkStep
from plc_runtime.io.body import BodyPose, Posture


@dataclass(frozen=True, slots=True)
class Segment:
    """One piece of motion on the absolute timeline: from (x0, y0) at t0 to (x1, y1) at t1.

    A standing segment has equal ends; a reach segment also has a target and an arm. ``distance0_m``
    is the distance walked before this segment (the gait phase continues across segments).
    """

    t0: float
    t1: float
    x0: float
    y0: float
    x1: float
    y1: float
    heading_rad: float
    posture: Posture
    distance0_m: float = 0.0
    reach_to_m: tuple[float, float, float] | None = None
    arm: str = "right"
    speed_mps: float = 0.0
    # The (t1, x1, y1) this segment was cut from: the first part of a split interpolates on the
    # whole walk, so a pose already computed never changes by a rounding (replans need that).
    whole: tuple[float, float, float] | None = None

    def moved(self, t0: float) -> Segment:
        whole = None if self.whole is None else (self.whole[0] + t0 - self.t0, *self.whole[1:])
        return replace(self, t0=t0, t1=t0 + (self.t1 - self.t0), whole=whole)


def _heading(x0: float, y0: float, x1: float, y1: float, fallback: float) -> float:
    if math.hypot(x1 - x0, y1 - y0) < 1e-9:
        return fallback
    return math.atan2(y1 - y0, x1 - x0)


def _arm_for(arm: str, x: float, y: float, heading: float, target: tuple[float, float, float]) -> str:
    if arm != "nearest":
        return arm
    # the target's side of the body: positive cross product = to the person's left
    cross = math.cos(heading) * (target[1] - y) - math.sin(heading) * (target[0] - x)
    return "left" if cross > 0 else "right"


class _Builder:
    """Appends segments while tracking where the person is, which way they face and how far they walked."""

    def __init__(self, t: float, x: float, y: float, heading: float):
        self.t, self.x, self.y, self.heading = t, x, y, heading
        self.distance = 0.0
        self.segments: list[Segment] = []

    def walk(self, x: float, y: float, speed: float, posture: Posture = Posture.WALKING) -> None:
        length = math.hypot(x - self.x, y - self.y)
        if length < 1e-9:
            return
        self.heading = _heading(self.x, self.y, x, y, self.heading)
        duration = length / speed
        self.segments.append(
            Segment(
                self.t,
                self.t + duration,
                self.x,
                self.y,
                x,
                y,
                self.heading,
                posture,
                self.distance,
                speed_mps=speed,
            )
        )
        self.t += duration
        self.distance += length
        self.x, self.y = x, y

    def stand(self, duration: float, heading: float | None = None) -> None:
        if heading is not None:
            self.heading = heading
        if duration <= 0:
            return
        self.segments.append(
            Segment(
                self.t,
                self.t + duration,
                self.x,
                self.y,
                self.x,
                self.y,
                self.heading,
                Posture.STANDING,
                self.distance,
            )
        )
        self.t += duration

    def reach(self, target: tuple[float, float, float], duration: float, arm: str) -> None:
        towards = _heading(self.x, self.y, target[0], target[1], self.heading)
        bearing = math.atan2(math.sin(towards - self.heading), math.cos(towards - self.heading))
        if abs(bearing) > math.pi / 2:  # a point behind: turn to it; one in front: reach without turning
            self.heading = towards
        side = _arm_for(arm, self.x, self.y, self.heading, target)
        self.segments.append(
            Segment(
                self.t,
                self.t + duration,
                self.x,
                self.y,
                self.x,
                self.y,
                self.heading,
                Posture.REACHING,
                self.distance,
                target,
                side,
            )
        )
        self.t += duration

    def work(self, step: WorkStep) -> None:
        end = self.t + step.duration_s
        target = step.reach_to.tuple()
        self.heading = _heading(self.x, self.y, target[0], target[1], self.heading)
        while self.t < end - 1e-9:
            reach_s = min(step.reach_s, end - self.t)
            self.reach(target, reach_s, step.arm)
            self.stand(min(step.reach_every_s - step.reach_s, end - self.t))


def _script(cfg: PersonConfig, robot_xy: tuple[float, float]) -> tuple[list[Segment], float]:
    """The person's script as segments, and the time they leave the scene (inf = never)."""
    if cfg.waypoints:
        first = cfg.waypoints[0]
        heading = _heading(first.x_m, first.y_m, *robot_xy, 0.0)
        if len(cfg.waypoints) > 1:
            heading = _heading(first.x_m, first.y_m, cfg.waypoints[1].x_m, cfg.waypoints[1].y_m, heading)
        b = _Builder(cfg.appear_s, first.x_m, first.y_m, heading)
        b.stand(first.dwell_s)
        for wp in cfg.waypoints[1:]:
            b.walk(wp.x_m, wp.y_m, wp.speed_mps)
            b.stand(wp.dwell_s)
        return b.segments, (b.t if cfg.leave_after_last else math.inf)
    assert cfg.start is not None
    start = cfg.start
    heading = (
        start.heading_rad if start.heading_rad is not None else _heading(start.x_m, start.y_m, *robot_xy, 0.0)
    )
    b = _Builder(cfg.appear_s, start.x_m, start.y_m, heading)
    return b.segments, _compile(b, cfg.timeline)


def _compile(b: _Builder, steps: Sequence[StepConfig]) -> float:
    """Append the segments of ``steps`` to ``b``; the time the person leaves the scene (inf = never)."""
    gone = math.inf
    for step in steps:
        if step.walk is not None:
            b.walk(step.walk.x_m, step.walk.y_m, step.walk.speed_mps)
        elif step.stand is not None:
            b.stand(step.stand.duration_s, step.stand.heading_rad)
        elif step.work is not None:
            b.work(step.work)
        elif step.reach is not None:
            b.reach(step.reach.to.tuple(), step.reach.duration_s, step.reach.arm)
        elif step.leave is not None:
            b.walk(step.leave.x_m, step.leave.y_m, step.leave.speed_mps, Posture.LEAVING)
            gone = b.t
    return gone


def _position(segment: Segment, t: float) -> tuple[float, float]:
    t1, x1, y1 = segment.whole or (segment.t1, segment.x1, segment.y1)
    span = t1 - segment.t0
    a = 0.0 if span <= 0 else min(1.0, max(0.0, (min(t, segment.t1) - segment.t0) / span))
    return segment.x0 + a * (x1 - segment.x0), segment.y0 + a * (y1 - segment.y0)


def _split(segments: list[Segment], t: float) -> int:
    """Split the walking or standing segment that contains ``t`` at ``t``; return the index of the
    first segment starting at or after ``t`` (reaches are not split: the index after the reach)."""
    for i, s in enumerate(segments):
        if s.t1 <= t:
            continue
        if s.t0 >= t:
            return i
        if s.posture is Posture.REACHING:
            return i + 1
        x, y = _position(s, t)
        walked = s.distance0_m + math.hypot(x - s.x0, y - s.y0)
        first = replace(s, t1=t, x1=x, y1=y, whole=s.whole or (s.t1, s.x1, s.y1))
        second = replace(s, t0=t, x0=x, y0=y, distance0_m=walked)
        segments[i : i + 1] = [first, second]
        return i + 1
    return len(segments)


def _insert(segments: list[Segment], index: int, extra: list[Segment]) -> None:
    """Insert ``extra`` (which starts where segment ``index`` starts) and delay everything after it."""
    if not extra:
        return
    delay = extra[-1].t1 - extra[0].t0
    walked = sum(math.hypot(s.x1 - s.x0, s.y1 - s.y0) for s in extra)
    tail = [replace(s.moved(s.t0 + delay), distance0_m=s.distance0_m + walked) for s in segments[index:]]
    segments[index:] = [*extra, *tail]


def _where(segments: list[Segment], index: int, t: float) -> tuple[float, float, float, float]:
    """Position, heading and walked distance at the start of segment ``index`` (or the end of the script)."""
    if index < len(segments):
        s = segments[index]
        return s.x0, s.y0, s.heading_rad, s.distance0_m
    s = segments[-1]
    return s.x1, s.y1, s.heading_rad, s.distance0_m + math.hypot(s.x1 - s.x0, s.y1 - s.y0)


def _antagonistic(
    segments: list[Segment],
    end_s: float,
    cfg: BehaviourConfig,
    rng: np.random.Generator,
    robot_xy: tuple[float, float],
) -> None:
    t = segments[0].t0 if segments else 0.0
    while True:
        t += float(rng.exponential(cfg.mean_interval_s))
        if t >= end_s or t >= (segments[-1].t1 if segments else t):
            return
        index = _split(segments, t)
        if index >= len(segments):
            return
        x, y, heading, walked = _where(segments, index, t)
        start = segments[index].t0
        distance = math.hypot(x - robot_xy[0], y - robot_xy[1])
        if distance <= cfg.approach_distance_m:
            continue
        u = cfg.approach_distance_m / distance
        near = (robot_xy[0] + (x - robot_xy[0]) * u, robot_xy[1] + (y - robot_xy[1]) * u)
        b = _Builder(start, x, y, heading)
        b.distance = walked
        b.walk(*near, cfg.speed_mps)
        b.stand(float(rng.uniform(*cfg.linger_s)))
        b.walk(x, y, cfg.speed_mps)
        _insert(segments, index, b.segments)
        t = b.t


def _keep_away(x: float, y: float, robot_xy: tuple[float, float], keep_m: float) -> tuple[float, float]:
    dx, dy = x - robot_xy[0], y - robot_xy[1]
    distance = math.hypot(dx, dy)
    if distance >= keep_m:
        return x, y
    if distance < 1e-9:
        return robot_xy[0] + keep_m, robot_xy[1]
    return robot_xy[0] + dx * keep_m / distance, robot_xy[1] + dy * keep_m / distance


def _helpful(
    segments: list[Segment],
    end_s: float,
    cfg: BehaviourConfig,
    rng: np.random.Generator,
    robot_xy: tuple[float, float],
) -> list[Segment]:
    kept: list[Segment] = []
    for s in segments:
        x0, y0 = _keep_away(s.x0, s.y0, robot_xy, cfg.keep_distance_m)
        x1, y1 = _keep_away(s.x1, s.y1, robot_xy, cfg.keep_distance_m)
        target = s.reach_to_m
        if target is not None:
            tx, ty = _keep_away(target[0], target[1], robot_xy, cfg.keep_distance_m)
            target = (tx, ty, target[2])
        kept.append(replace(s, x0=x0, y0=y0, x1=x1, y1=y1, reach_to_m=target))
    t = kept[0].t0 if kept else 0.0
    while kept:
        t += float(rng.exponential(cfg.mean_interval_s))
        if t >= end_s or t >= kept[-1].t1:
            break
        index = _split(kept, t)
        if index >= len(kept):
            break
        x, y, heading, walked = _where(kept, index, t)
        b = _Builder(kept[index].t0, x, y, heading)
        b.distance = walked
        b.stand(float(rng.uniform(*cfg.pause_s)))
        _insert(kept, index, b.segments)
        t = b.t
    return kept


def _behave(
    segments: list[Segment],
    end_s: float,
    cfg: BehaviourConfig,
    rng: np.random.Generator,
    robot_xy: tuple[float, float],
) -> list[Segment]:
    """The segments as the behaviour changes them up to ``end_s`` (indifferent: unchanged)."""
    if cfg.kind == "antagonistic":
        _antagonistic(segments, end_s, cfg, rng, robot_xy)
    elif cfg.kind == "helpful":
        segments = _helpful(segments, end_s, cfg, rng, robot_xy)
    return segments


def _step_length_m(height_m: float, speed_mps: float) -> float:
    """Step length grows with speed; about 0.4 H at a brisk 1.4 m/s."""
    return 0.4 * height_m * math.sqrt(min(speed_mps, 2.0) / 1.4)


def _reach_extension(progress: float) -> float:
    """Arm out over the first 30 % of a reach, hold, back over the last 30 % (smooth ramps)."""
    if progress < 0.3:
        return 0.5 - 0.5 * math.cos(math.pi * progress / 0.3)
    if progress > 0.7:
        return 0.5 - 0.5 * math.cos(math.pi * (1.0 - progress) / 0.3)
    return 1.0


class Person:
    """The pose of one person at time t, or None while they are not in the scene."""

    def __init__(
        self,
        cfg: PersonConfig,
        robot_xy: tuple[float, float] = (0.0, 0.0),
        seed: int = 0,
        index: int = 0,
        horizon_s: float = math.inf,
    ):
        self.name = cfg.name
        self.height_m = cfg.height_m
        self.appear_s = cfg.appear_s
        segments, self.gone_s = _script(cfg, robot_xy)
        if not segments:  # a single waypoint without dwell: they stand there
            if cfg.waypoints:
                x, y = cfg.waypoints[0].x_m, cfg.waypoints[0].y_m
            else:
                x, y = (cfg.start.x_m, cfg.start.y_m) if cfg.start is not None else (0.0, 0.0)
            segments = [Segment(cfg.appear_s, cfg.appear_s, x, y, x, y, 0.0, Posture.STANDING)]
        behaviour = cfg.behaviour
        self.robot_xy = robot_xy
        if behaviour.kind != "indifferent":
            rng = np.random.default_rng([seed, 200 + index])
            script_end_s = segments[-1].t1
            if self.gone_s == math.inf and script_end_s < horizon_s < math.inf:
                # a person who stays after the script still behaves until the run ends
                last = segments[-1]
                walked = last.distance0_m + math.hypot(last.x1 - last.x0, last.y1 - last.y0)
                segments.append(Segment(script_end_s, horizon_s, last.x1, last.y1, last.x1, last.y1,
                                        last.heading_rad, Posture.STANDING, walked))
            segments = _behave(segments, min(horizon_s, self.gone_s), behaviour, rng, robot_xy)
            if self.gone_s != math.inf:  # leaving happens as late as the behaviour delayed the script
                self.gone_s += segments[-1].t1 - script_end_s
        self.segments = segments
        self._starts = [s.t0 for s in segments]
        self.queried_until_s = -math.inf  # the latest time anyone asked where this person is

    @property
    def end_s(self) -> float:
        """The end of the script (the person then stands where they are, or has left)."""
        return self.segments[-1].t1

    def replan(
        self,
        t_s: float,
        steps: Sequence[StepConfig],
        behaviour: BehaviourConfig | None = None,
        rng: np.random.Generator | None = None,
    ) -> float:
        """From ``t_s`` on, the person follows ``steps`` instead of the rest of the script; returns
        the time the new steps end.

        For an event-driven person (a decision taken during the run): only the future changes, so
        every device that already looked at this person keeps its answer and the run stays a pure
        function of time. ``t_s`` must therefore lie after every time anyone has asked about
        (``queried_until_s``). A walk or a stand in progress is cut at ``t_s``; a reach in progress
        is finished first. ``behaviour`` (with ``rng``) perturbs the new steps as it would a script.
        """
        if t_s <= self.queried_until_s:
            raise ValueError(
                f"{self.name}: a replan at {t_s:.6f} s would change what was seen at "
                f"{self.queried_until_s:.6f} s"
            )
        if t_s < self.appear_s or t_s >= self.gone_s:
            raise ValueError(f"{self.name}: not in the scene at {t_s:.6f} s")
        segments = list(self.segments)
        kept = segments[: _split(segments, t_s)]
        x, y, heading, walked = _where(segments, len(kept), t_s)
        b = _Builder(max(t_s, kept[-1].t1) if kept else t_s, x, y, heading)
        b.distance = walked
        gone = _compile(b, steps)
        fresh = b.segments
        if fresh and behaviour is not None and rng is not None and behaviour.kind != "indifferent":
            end = fresh[-1].t1
            fresh = _behave(fresh, end, behaviour, rng, self.robot_xy)
            if gone != math.inf:
                gone += fresh[-1].t1 - end
        self.segments = kept + fresh
        self._starts = [s.t0 for s in self.segments]
        self.gone_s = gone
        return self.segments[-1].t1

    def segment(self, t_s: float) -> Segment | None:
        if t_s > self.queried_until_s:
            self.queried_until_s = t_s
        return self._segment_at(t_s)

    def _segment_at(self, t_s: float) -> Segment | None:
        if t_s < self.appear_s or t_s >= self.gone_s:
            return None
        i = max(0, bisect.bisect_right(self._starts, t_s) - 1)
        return self.segments[i]

    def planned_position(self, t_s: float) -> tuple[float, float] | None:
        """Where the current plan puts the person at ``t_s``, for a decision about it: unlike
        ``position`` this is not a look at the person, so a replan at ``t_s`` stays allowed."""
        s = self._segment_at(t_s)
        return None if s is None else _position(s, t_s)

    def position(self, t_s: float) -> tuple[float, float] | None:
        s = self.segment(t_s)
        return None if s is None else _position(s, t_s)

    def pose(self, t_s: float) -> BodyPose | None:
        s = self.segment(t_s)
        if s is None:
            return None
        x, y = _position(s, t_s)
        if s.posture in (Posture.WALKING, Posture.LEAVING) and t_s < s.t1:
            step = _step_length_m(self.height_m, s.speed_mps)
            walked = s.distance0_m + math.hypot(x - s.x0, y - s.y0)
            # one gait cycle (two steps) per 2 step lengths walked
            return BodyPose(x, y, s.heading_rad, self.height_m, s.posture, math.pi * walked / step, step)
        if s.posture is Posture.REACHING and s.reach_to_m is not None and t_s < s.t1:
            progress = (t_s - s.t0) / (s.t1 - s.t0)
            return BodyPose(
                x,
                y,
                s.heading_rad,
                self.height_m,
                Posture.REACHING,
                reach_to_m=s.reach_to_m,
                extension=_reach_extension(progress),
                arm=s.arm,
            )
        return BodyPose(x, y, s.heading_rad, self.height_m, Posture.STANDING)
