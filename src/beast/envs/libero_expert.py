"""LIBERO's scripted experts: one pick-and-place from the privileged state for every task whose goal is one placement.

Covered: every task whose BDDL goal is one object ``On`` another, ``On`` a fixture's surface (the
stove's cook region, the cabinet's top: a site the environment reports in ``obs["sites"]``) or
``In`` an object's region (all of LIBERO-Spatial and LIBERO-Object, and of LIBERO-Goal and
LIBERO-90 the tasks with such a goal); asking for another task's expert is an error naming its
goal. Their success per task: docs/results/libero.md.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from beast.envs.libero_tasks import BOXES, TASKS, suite_objects
from beast.envs.libero_tasks import check_task as _check_task

__all__ = ["LiberoExpert"]


def _box_corners(kind: str) -> np.ndarray:
    """The 8 corners (8, 3) of an object kind's collision box in its body frame (``libero_tasks.json``)."""
    box = BOXES[kind]
    low, high = np.array(box["low"]), np.array(box["high"])
    return np.array([[(low, high)[k >> i & 1][i] for i in range(3)] for k in range(8)])


def _kind(name: str) -> str:
    return name.rsplit("_", 1)[0]  # akita_black_bowl_1 -> akita_black_bowl


def _rotation(quat_xyzw: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(quat_xyzw).as_matrix()


DOWN = np.diag([1.0, -1.0, -1.0])  # the gripper pointing down, fingers closing along the world's y axis


class LiberoExpert:
    """A scripted pick-and-place from the privileged state: above the object, down, grasp, up, over the goal, release.

    It reads ``obs["env_state"]`` (the end effector and the poses of the suite's objects) and, for
    a goal on a fixture, ``obs["sites"]``, so it runs through the episode loop like any policy,
    with each object kind's collision box (``libero_tasks.json``) for the geometry. The object and
    the goal are the task's BDDL goal (``On`` an object or a fixture's surface, ``In`` an object's
    region); onto a fixture it lowers until the arm stops going down (the surface may stand above
    its site). A bowl is taken by its rim, on the side with
    the most room, fingers across the wall; any other object at its centre, fingers across its
    narrow side. Proportional control on the end-effector position and orientation (pointing
    down, turned about the vertical for the grasp), one action per call; an object taken out of a
    fixture (a drawer: ``obs["inside"]``) is lifted and carried at half speed, since a rim grasp
    made between a drawer's walls holds it less firmly.
    """

    # (phase, steps at most): above the grasp point, down to it, close, lift, over the goal, lower, open.
    PHASES = (("above", 80), ("down", 40), ("close", 12), ("lift", 60), ("carry", 100), ("lower", 60), ("open", 8))
    FLAT = 0.03  # m: objects lower than this (a plate) are not picked up: moving them is a push, not covered

    def __init__(self, task: str) -> None:
        self.task = _check_task(task)
        goal = TASKS[self.task]["goal"]
        if len(goal) != 1 or goal[0][0] not in ("On", "In") or len(goal[0]) != 3:
            raise ValueError(f"no scripted expert for {self.task!r} (its goal {goal} is not one pick-and-place)")
        relation, obj, target = goal[0]
        owner = target.removesuffix("_contain_region")
        self.objects = suite_objects(TASKS[self.task]["suite"])
        if obj not in self.objects or _kind(obj) not in BOXES:
            raise ValueError(f"no scripted expert for {self.task!r}: {obj} is not a known movable object")
        # The goal: a movable object (its pose in the state), or a fixture's surface (On a site: obs["sites"]).
        self.site = None
        if owner not in self.objects:
            if relation != "On" or target in TASKS[self.task]["objects"]:
                raise ValueError(f"no scripted expert for {self.task!r}: {target} is neither a movable object nor a "
                                 "fixture's surface")  # fmt: skip
            self.site = target
        elif _kind(owner) not in BOXES:
            raise ValueError(f"no scripted expert for {self.task!r}: {owner} is not a known movable object")
        self.object, self.target = obj, owner
        self._obj = 8 + 7 * self.objects.index(obj)
        self._sites: dict[str, np.ndarray] = {}
        self._inside: dict[str, np.ndarray] = {}
        box = BOXES[_kind(obj)]
        if self.site is not None and box["high"][2] - box["low"][2] < self.FLAT:
            raise ValueError(f"no scripted expert for {self.task!r}: {obj} is flat, and pushing it is not covered")
        self.reset()

    def reset(self) -> None:
        self.phase, self.count, self.waypoint, self.yaw = 0, 0, None, 0.0
        self.hold = np.zeros(3)  # the object's bottom centre relative to the end effector, from the lift on
        self.heights: list[float] = []  # the end effector's heights while lowering onto a fixture

    def _goal_corners(self, state: np.ndarray) -> np.ndarray:
        """The corners (8, 3) of the goal: the target object's box, or the fixture site's (axis-aligned)."""
        if self.site is None:
            return self._pose(state, self.target)[0]
        if self.site not in self._sites:
            raise ValueError(f"the expert of {self.task!r} needs obs['sites'][{self.site!r}] (LiberoEnv reports it)")
        site = self._sites[self.site]
        signs = np.array([[(-1, 1)[k >> i & 1] for i in range(3)] for k in range(8)])
        return site[:3] + signs * site[3:6]

    def _pose(self, state: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
        """An object's box corners in the world (8, 3) and its position (3,)."""
        i = 8 + 7 * self.objects.index(name)
        pos, quat = state[i : i + 3], state[i + 3 : i + 7]
        return pos + _box_corners(_kind(name)) @ _rotation(quat).T, pos

    def _room(self, state: np.ndarray, point: np.ndarray, direction: np.ndarray, z: float) -> float:
        """How far (m) the gripper open at ``point`` (height ``z``, fingers along ``direction``) is from other objects.

        The fingers (0.10 m along ``direction``, 0.03 m across, reaching 0.02 m below ``z``) and the
        hand above them (0.22 m by 0.07 m, from 0.04 m above ``z``) against each other object's
        footprint (a circle around its box) where that object rises above them.
        """
        across = np.array([-direction[1], direction[0]])
        room = 0.15
        if self.object in self._inside:  # the walls of the fixture it starts in (a drawer): stay inside its region
            room = min(room, self._room_inside(self._inside[self.object], point, direction, z))
        for other in self.objects:
            i = 8 + 7 * self.objects.index(other)
            if other == self.object or not np.any(state[i : i + 3]):
                continue
            corners = self._pose(state, other)[0]
            top, middle = corners[:, 2].max(), corners.mean(0)[:2]
            radius = 0.5 * float(np.min(corners.max(0)[:2] - corners.min(0)[:2]))
            rel = middle - point
            for length, width, bottom in ((0.10, 0.03, z - 0.02), (0.22, 0.07, z + 0.04)):
                if top <= bottom:
                    continue
                outside = np.maximum(np.abs([rel @ direction, rel @ across]) - [length / 2, width / 2], 0.0)
                room = min(room, float(np.linalg.norm(outside)) - radius)
        return room

    @staticmethod
    def _room_inside(box: np.ndarray, point: np.ndarray, direction: np.ndarray, z: float) -> float:
        """How far (m) the fingers open at ``point`` (along ``direction``) stay inside a region's box, horizontally.

        ``box``: centre (3), rotation (9, row-major), half sizes (3) of the region (a drawer's inside). The
        fingers (0.10 m along ``direction``, 0.03 m across, reaching 0.02 m below ``z``) count when the
        region's top is above their bottom; the margin is the least distance of a finger's end to a side.
        """
        centre, rotation, half = box[:3], box[3:12].reshape(3, 3), box[12:15]
        vertical = int(np.argmax(np.abs(rotation[2])))  # the box axis closest to the world's z
        if centre[2] + half[vertical] <= z - 0.02:
            return 0.15
        room = 0.15
        for k in range(3):
            if k == vertical:
                continue
            axis = rotation[:2, k] / (np.linalg.norm(rotation[:2, k]) + 1e-9)
            for end in (point + 0.05 * direction, point - 0.05 * direction):
                reach = abs((end - centre[:2]) @ axis) + 0.015 * abs(np.array([-direction[1], direction[0]]) @ axis)
                room = min(room, float(half[k] - reach))
        return room

    def _grasp(self, state: np.ndarray) -> tuple[np.ndarray, float]:
        """The grasp point (3,) and the gripper's yaw (rad) for it: of the candidates, the one with most room."""
        corners = self._pose(state, self.object)[0]
        centre = corners.mean(0)
        candidates = []  # (point (2,), finger direction (2,), height, preference)
        if "bowl" in self.object:  # by the rim, fingers across the wall (radially)
            radius = 0.5 * float(np.mean(corners.max(0)[:2] - corners.min(0)[:2])) - 0.006
            z = corners[:, 2].max() - 0.015
            for theta in np.linspace(-np.pi, np.pi, 16, endpoint=False):
                ray = np.array([np.cos(theta), np.sin(theta)])
                # fixtures (cabinets, stoves) are not in the state: lean to the side facing the robot (-x)
                candidates.append((centre[:2] + radius * ray, ray, z, -0.01 * abs(np.angle(-np.exp(1j * theta)))))
        else:  # at the centre or along the long side, fingers across the short side
            extents = corners.max(0) - corners.min(0)
            box = BOXES[_kind(self.object)]
            axes = _rotation(state[self._obj + 3 : self._obj + 7]) * (np.array(box["high"]) - box["low"])
            flat = sorted(range(3), key=lambda k: abs(axes[2, k]) / (np.linalg.norm(axes[:, k]) + 1e-9))[:2]
            short = min(flat, key=lambda k: np.linalg.norm(axes[:2, k]))
            long = max(flat, key=lambda k: np.linalg.norm(axes[:2, k]))
            direction = axes[:2, short] / (np.linalg.norm(axes[:2, short]) + 1e-9)
            if extents[0] > 0.85 * extents[1] and extents[1] > 0.85 * extents[0]:
                direction = np.array([0.0, 1.0])  # round enough: no turn
            along = axes[:2, long] / (np.linalg.norm(axes[:2, long]) + 1e-9)
            reach = max(0.0, 0.5 * float(np.linalg.norm(axes[:2, long])) - 0.02)  # stay 2 cm inside its ends
            z = max(centre[2], corners[:, 2].min() + 0.012)
            for shift in np.linspace(-reach, reach, 5) if reach > 0.005 else [0.0]:
                candidates.append((centre[:2] + shift * along, direction, z, -0.1 * abs(shift)))
        point, direction, z, _ = max(candidates, key=lambda c: min(self._room(state, c[0], c[1], c[2]), 0.03) + c[3])
        yaw = float(np.arctan2(direction[0], -direction[1]))  # Rz(yaw) @ DOWN closes along `direction`
        yaw = (yaw + np.pi / 2) % np.pi - np.pi / 2  # the fingers are symmetric: the smaller turn
        return np.array([point[0], point[1], z]), yaw

    def _waypoint(self, state: np.ndarray) -> np.ndarray:
        """Where the end effector goes in the current phase, fixed when the phase starts."""
        name = self.PHASES[self.phase][0]
        eef = state[:3]
        if name in ("above", "down"):
            grasp, self.yaw = self._grasp(state)
            if name == "down":
                return grasp
            top = self._pose(state, self.object)[0][:, 2].max()
            return np.array([grasp[0], grasp[1], max(grasp[2] + 0.07, top + 0.05)])  # the fingers clear its top
        if name in ("close", "open"):
            return eef.copy()
        goal_corners = self._goal_corners(state)
        top = goal_corners[:, 2].max()
        if name == "lift":
            corners, _ = self._pose(state, self.object)
            self.hold = np.array([*corners.mean(0)[:2], corners[:, 2].min()]) - eef
            # low: far from its base the arm reaches little height
            self.carry_z = max(eef[2] + 0.08, top - self.hold[2] + 0.05)
            return np.array([eef[0], eef[1], self.carry_z])
        xy = goal_corners.mean(0)[:2] - self.hold[:2]
        if name == "carry":
            return np.array([xy[0], xy[1], self.carry_z])
        clear = 0.03 if "basket" in self.target else 0.01
        return np.array([xy[0], xy[1], top + clear - self.hold[2]])  # lower

    def predict_chunk(self, obs: dict[str, Any]) -> np.ndarray:
        state = np.asarray(obs["env_state"], dtype=np.float64)
        self._sites = obs.get("sites", {})
        self._inside = obs.get("inside", {})
        if self.phase >= len(self.PHASES):  # done: rise with the gripper open
            return np.array([[0, 0, 0.5, 0, 0, 0, -1.0]])
        if self.waypoint is None:
            self.waypoint = self._waypoint(state)
        name, most = self.PHASES[self.phase]
        self.count += 1
        eef = state[:3]
        from scipy.spatial.transform import Rotation

        current = Rotation.from_rotvec(state[3:6]).as_matrix()
        wanted = Rotation.from_euler("z", self.yaw).as_matrix() @ DOWN
        turn = Rotation.from_matrix(wanted @ current.T).as_rotvec() * [0.0, 0.0, 1.0]  # the yaw only
        reached = np.linalg.norm(self.waypoint - eef) < (0.015 if name in ("lift", "carry") else 0.01)
        reached = reached and (name not in ("above", "down") or np.linalg.norm(turn) < 0.05)
        grip = 1.0 if name in ("close", "lift", "carry", "lower") else -1.0
        gain = 1.0 if name in ("lift", "carry") and self.object in self._inside else 2.0
        move = np.clip((self.waypoint - eef) / 0.05 * gain, -gain / 2, gain / 2)
        if name == "lower" and self.site is not None:  # a fixture's surface may stand above its site: stop on it
            self.heights.append(float(eef[2]))
            reached = reached or (len(self.heights) > 8 and self.heights[-8] - self.heights[-1] < 0.002)
        if self.count >= most or (reached and name not in ("close", "open")):
            self.phase, self.count, self.waypoint = self.phase + 1, 0, None
        return np.concatenate([move, np.clip(turn / 0.5 * 2.0, -1.0, 1.0), [grip]])[None]


# ---------------------------------------------------------------- the benchmark
