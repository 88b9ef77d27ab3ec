"""Distances between the robot's capsules and the person's joints: the closest pair over the whole arm.

The robot is a set of capsules (a segment and a radius each: every link, the tool and the payload,
docs/safety.md "Distances over the whole arm"); each valid skeleton joint is a sphere of radius
``camera.joint_radius_m``. The distance of a joint to a capsule is the distance from the joint's
centre to the nearest point of the capsule's segment, minus both radii (negative: they overlap).
The camera stage and ``check`` take their distances from here; numpy over (joints x capsules), no
Python loop, since the scan runs it at 500 Hz.
"""

from __future__ import annotations

import math

import numpy as np

from plc_runtime.image import FloatArray, RobotGeometry
from plc_runtime.logic import kernels

PLAUSIBLE_M = 1000.0  # a joint or robot point farther than this from the cell origin is a bad value


def _owned(values: FloatArray) -> FloatArray:
    """``values`` as a C-ordered, writeable float64 array (copied only if it is not one already: the
    compiled kernels take exactly that type, logic/kernels.py)."""
    array: FloatArray = np.ascontiguousarray(values, dtype=np.float64)
    return array if array.flags.writeable else array.copy()


class Capsules:
    """N capsules: (N, 2, 3) segment ends and (N,) radii, and, made on first use, their rows for the
    numpy path: one contiguous (8, 1, N) array of the segment starts (3), the start-to-end vectors
    (3), 1 / |vector|^2 and the radii, so that one copy tiles them against a frame's joints. The
    compiled path (logic/kernels.py) works from the ends and radii; both do the same operations."""

    __slots__ = ("_rows", "radius_m", "segments_m")

    def __init__(self, segments_m: FloatArray, radii_m: FloatArray):
        self.segments_m: FloatArray = _owned(segments_m)
        self.radius_m: FloatArray = _owned(radii_m)
        self._rows: FloatArray | None = None

    @classmethod
    def of(cls, segments_m: FloatArray, radii_m: FloatArray) -> Capsules:
        """From (N, 2, 3) segment ends and (N,) radii."""
        return cls(segments_m, radii_m)

    @classmethod
    def of_points(cls, points_m: FloatArray) -> Capsules:
        """Points as spheres of radius 0 (a robot known only by a few points)."""
        points = np.asarray(points_m, dtype=np.float64)
        return cls(np.stack((points, points), axis=1), np.zeros(len(points)))

    @property
    def rows(self) -> FloatArray:
        """The (8, 1, N) rows (made once per capsules object)."""
        if self._rows is None:
            ends = self.segments_m
            rows = np.empty((8, 1, len(ends)))
            rows[0:3, 0] = ends[:, 0].T
            axis = np.subtract(ends[:, 1].T, rows[0:3, 0], out=rows[3:6, 0])
            # a sphere's axis is 0, so its along-parameter is 0 whatever the inverse: no division by 0
            np.divide(1.0, np.maximum(np.add.reduce(axis * axis, 0), 1e-18), out=rows[6, 0])
            rows[7, 0] = self.radius_m
            self._rows = rows
        return self._rows

    def __len__(self) -> int:
        return len(self.radius_m)


def columns_of(joints_m: FloatArray) -> FloatArray:
    """(J, 3) joints as the (3, J, 1) array ``closest_m`` takes (built once per frame)."""
    columns: FloatArray = np.ascontiguousarray(np.asarray(joints_m, dtype=np.float64).T)[:, :, None]
    return columns


def capsules_of(geometry: RobotGeometry | None) -> Capsules | None:
    """The robot's capsules if its geometry is usable, else None (then the reach envelope is used).

    A geometry that carries no capsules (``segments_m`` empty) counts by its points (TCP, wrist,
    elbow) as spheres of radius 0; a malformed, NaN or absurd one is unusable."""
    if geometry is None:
        return None
    segments, radii = geometry.segments_m, geometry.radii_m
    if isinstance(segments, np.ndarray) and segments.ndim == 3 and segments.shape[0] > 0:
        if (
            segments.shape[1:] != (2, 3)
            or not isinstance(radii, np.ndarray)
            or radii.shape != segments.shape[:1]
        ):
            return None
        # all False for NaN: a NaN or absurd end, or a negative or absurd radius, is unusable
        low_m, high_m = extent(segments)
        if not (low_m > -PLAUSIBLE_M and high_m < PLAUSIBLE_M):
            return None
        low_m, high_m = extent(radii)
        if not (low_m >= 0.0 and high_m < 10.0):
            return None
        return Capsules.of(segments, radii)
    points = geometry.points_m
    if not plausible(points, (3, 3)):
        return None
    return Capsules.of_points(points)


def extent(values: FloatArray) -> tuple[float, float]:
    """(min, max) of a float array, (nan, nan) if it holds a NaN: one compiled pass when the kernels
    are loaded, else numpy's two reductions."""
    compiled = kernels.loaded()
    if compiled is not None and kernels.fits(values):
        return compiled.extent(values)
    return float(values.min()), float(values.max())


def plausible(points: object, shape: tuple[int, ...]) -> bool:
    """Whether ``points`` is a float array of ``shape`` with every coordinate finite and within
    ``PLAUSIBLE_M`` of the cell origin."""
    if not isinstance(points, np.ndarray) or points.shape != shape:
        return False
    low_m, high_m = extent(points)
    return low_m > -PLAUSIBLE_M and high_m < PLAUSIBLE_M  # also False for NaN


class _Tiles:
    """A frame's joints and the robot's capsules copied side by side to (J, N) once each, with the
    work arrays of one query: every step is then one ufunc over contiguous arrays of one shape (numpy
    broadcasting (3, J, 1) against (3, 1, N) costs several times more on arrays this small)."""

    def __init__(self, joints: int, capsules: int):
        self.shape = (joints, capsules)
        self.joints = np.empty((3, joints, capsules))
        self.capsules = np.empty((8, joints, capsules))
        self.offsets = np.empty((3, joints, capsules))
        self.work = np.empty((3, joints, capsules))
        self.along = np.empty((joints, capsules))

    def surface_m(self) -> FloatArray:
        """(J, N) centre-to-surface distances: each joint to the nearest point of each segment (its
        parameter clamped to [0, 1]) minus the capsule's radius (the caller subtracts the joint's)."""
        start, axis, inverse, radius = (
            self.capsules[0:3],
            self.capsules[3:6],
            self.capsules[6],
            self.capsules[7],
        )
        offsets, work, along = self.offsets, self.work, self.along
        np.subtract(self.joints, start, out=offsets)
        np.multiply(offsets, axis, out=work)
        np.add(work[0], work[1], out=along)
        along += work[2]
        along *= inverse
        np.maximum(along, 0.0, out=along)  # np.clip costs several times more on small arrays
        np.minimum(along, 1.0, out=along)
        np.multiply(along, axis, out=work)
        offsets -= work
        offsets *= offsets
        distances: FloatArray = np.add(offsets[0], offsets[1])
        distances += offsets[2]
        np.sqrt(distances, out=distances)
        distances -= radius
        return distances


def _tiles_of(columns: FloatArray, capsules: Capsules) -> _Tiles:
    tiles = _Tiles(columns.shape[1], len(capsules))
    tiles.joints[...] = columns
    tiles.capsules[...] = capsules.rows
    return tiles


def pair_distances_m(joints_m: FloatArray, capsules: Capsules, joint_radius_m: float) -> FloatArray:
    """(J, N) surface distances of J joints (spheres of ``joint_radius_m``) to N capsules."""
    distances = _tiles_of(columns_of(joints_m), capsules).surface_m()
    if joint_radius_m:
        distances -= joint_radius_m
    return distances


def joint_distances_m(joints_m: FloatArray, capsules: Capsules, joint_radius_m: float) -> FloatArray:
    """(J,) distance of each joint to the nearest capsule."""
    compiled = kernels.loaded()
    if compiled is not None and len(capsules):
        distances: FloatArray = np.empty(len(joints_m))
        compiled.joint_closest(
            columns_of(joints_m)[:, :, 0], capsules.segments_m, capsules.radius_m, distances
        )
    else:
        distances = pair_distances_m(joints_m, capsules, 0.0).min(axis=1)
    if joint_radius_m:
        distances -= joint_radius_m
    return distances


def closest_pair(joints_m: FloatArray, capsules: Capsules, joint_radius_m: float) -> tuple[float, int, int]:
    """(distance, joint index, capsule index) of the closest pair; (inf, -1, -1) without joints."""
    if len(joints_m) == 0 or len(capsules) == 0:
        return math.inf, -1, -1
    distances = pair_distances_m(joints_m, capsules, joint_radius_m)
    joint, capsule = np.unravel_index(int(np.argmin(distances)), distances.shape)
    return float(distances[joint, capsule]), int(joint), int(capsule)


def closest_m(columns: FloatArray, capsules: Capsules, joint_radius_m: float) -> float:
    """The smallest pair distance from (3, J, 1) joint columns (``columns_of``)."""
    if columns.shape[1] == 0 or len(capsules) == 0:
        return math.inf
    compiled = kernels.loaded()
    if compiled is not None and kernels.fits(columns[:, :, 0]):
        return compiled.closest(columns[:, :, 0], capsules.segments_m, capsules.radius_m) - joint_radius_m
    return float(np.minimum.reduce(_tiles_of(columns, capsules).surface_m(), None)) - joint_radius_m


class ClosestPair:
    """``closest_m`` for the scan's hot path: it keeps the tiles of the last joints and the last
    capsules and copies in only the side that is a new object (the skeleton changes at the camera's
    rate, the robot's capsules once per RTDE package). The same operations, so the same bits.
    Built with ``compiled``, it loads the compiled kernels (logic/kernels.py) and uses them when
    numba is there: one call per query instead of the tiles."""

    def __init__(self, compiled: bool = False) -> None:
        self.kernels = kernels.load() if compiled else None
        self._tiles: _Tiles | None = None
        self._columns: FloatArray | None = None
        self._capsules: Capsules | None = None

    def closest_m(self, columns: FloatArray, capsules: Capsules, joint_radius_m: float) -> float:
        """As ``closest_m``; ``columns`` and ``capsules`` must not be changed in place once passed."""
        shape = (columns.shape[1], len(capsules))
        if 0 in shape:
            return math.inf
        if self.kernels is not None and kernels.fits(columns[:, :, 0]):
            distance = self.kernels.closest(columns[:, :, 0], capsules.segments_m, capsules.radius_m)
            return distance - joint_radius_m
        tiles = self._tiles
        if tiles is None or tiles.shape != shape:
            tiles = self._tiles = _Tiles(*shape)
            self._columns = self._capsules = None
        if columns is not self._columns:
            tiles.joints[...] = columns
            self._columns = columns
        if capsules is not self._capsules:
            tiles.capsules[...] = capsules.rows
            self._capsules = capsules
        return float(np.minimum.reduce(tiles.surface_m(), None)) - joint_radius_m
