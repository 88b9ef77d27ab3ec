"""The world the devices look at: the people in the cell and their bodies at any time.

A pure function of time (the persons are). It caches skeletons by pose: a person standing or
holding a reach has the same pose scan after scan, and a skeleton costs tens of microseconds.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence

from plc_runtime.config.person import PersonConfig
from plc_runtime.image import FloatArray
from plc_runtime.io.body import BodyPose, plane_cuts, skeleton
from plc_runtime.io.person import Person

Circle = tuple[float, float, float]  # x, y, radius (m)


class World:
    """The persons of a scenario; ``bodies(t)`` gives (person index, pose, joints) of those present."""

    def __init__(
        self,
        persons: Sequence[PersonConfig] = (),
        robot_xy: tuple[float, float] = (0.0, 0.0),
        seed: int = 0,
        horizon_s: float = float("inf"),
    ):
        self.persons = [Person(p, robot_xy, seed, i, horizon_s) for i, p in enumerate(persons)]
        self._skeletons: OrderedDict[BodyPose, FloatArray] = OrderedDict()

    def _skeleton(self, pose: BodyPose) -> FloatArray:
        joints = self._skeletons.get(pose)
        if joints is None:
            joints = skeleton(pose)
            joints.setflags(write=False)  # shared by every caller that asks for this pose
            self._skeletons[pose] = joints
            if len(self._skeletons) > 64:
                self._skeletons.popitem(last=False)
        return joints

    def bodies(self, t_s: float) -> list[tuple[int, BodyPose, FloatArray]]:
        """(person index, pose, joints) of everyone in the scene at ``t_s``."""
        result = []
        for i, person in enumerate(self.persons):
            pose = person.pose(t_s)
            if pose is not None:
                result.append((i, pose, self._skeleton(pose)))
        return result

    def cuts(self, t_s: float, plane_z_m: float) -> list[Circle]:
        """Every limb cross-section in the horizontal plane at ``plane_z_m``, over all persons."""
        circles: list[Circle] = []
        for _, pose, joints in self.bodies(t_s):
            circles.extend(plane_cuts(joints, pose.height_m, plane_z_m))
        return circles
