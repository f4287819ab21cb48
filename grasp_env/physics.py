"""The pymunk scene: a top-down table, one object body and kinematic disk fingers.

* The object is one dynamic body with one ``pymunk.Poly`` per convex part of the :class:`Shape`; its
  body origin is the shape's area centroid, so ``body.position`` and ``body.angle`` *are* the pose
  ``(x, y, theta)`` of the project convention (mass and moment are computed here, not by pymunk,
  so the centre of gravity is exactly the origin).
* ``table_model="quasi_static"``: ``space.damping = 0`` zeroes the object's velocity at every pymunk
  step, so it moves only while a finger pushes it (no sliding, no spinning) — the model the
  certificates assume. ``"coulomb"``: the object keeps its momentum and is braked by a pivot joint
  and a gear joint to the table with ``max_bias = 0`` and bounded force ``mu m g`` / torque
  ``mu m g r_eff`` (``r_eff`` = mean distance of the area from the centroid), i.e. Coulomb friction.
* Fingers are KINEMATIC circles (infinite mass): within a control step each moves at constant
  velocity along the straight segment from its position to its target, all fingers with one
  common parameter s, and ends exactly on the target. Friction lives on the shapes.

The space is rebuilt at every reset: pymunk replays bit-identically only from a fresh space.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pymunk

from certifier.geometry import Shape
from grasp_env.config import GRAVITY, EnvConfig

OBJECT_COLLISION_TYPE = 1
FINGER_COLLISION_TYPE = 2
#: Grid resolution (points per axis over the bounding box) for the friction radius integral.
FRICTION_RADIUS_GRID = 64


def _chipmunk_lib():
    """pymunk's cffi library (``None`` if this pymunk version does not expose it as expected)."""
    try:
        from pymunk._chipmunk import lib
    except ImportError:  # pragma: no cover - depends on the pymunk build
        return None
    needed = ("cpSpaceStep", "cpBodySetVelocity", "cpBodySetPosition", "cpBodyGetPosition", "cpBodyGetAngle",
              "cpArbiterGetCount", "cpArbiterGetDepth")
    return lib if all(hasattr(lib, n) for n in needed) else None


#: Direct Chipmunk calls skip ~4 µs of Python bookkeeping per ``Space.step`` (post-step callbacks
#: and deferred additions, which this scene never uses); the public API is the fallback.
_LIB = _chipmunk_lib()


def polygon_moment(vertices: np.ndarray, density: float) -> float:
    """Second moment of area of a polygon about the origin times ``density`` (kg m^2)."""
    x, y = vertices[:, 0], vertices[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    return float(density * np.sum(cross * (x * x + x * xn + xn * xn + y * y + y * yn + yn * yn)) / 12.0)


def friction_radius(shape: Shape) -> float:
    """Mean distance (m) of the shape's area from its centroid, on a fixed grid (deterministic)."""
    import shapely

    x0, y0, x1, y1 = shape.bounds
    xs = np.linspace(x0, x1, FRICTION_RADIUS_GRID)
    ys = np.linspace(y0, y1, FRICTION_RADIUS_GRID)
    gx, gy = np.meshgrid(xs, ys)
    inside = shapely.contains_xy(shape.polygon, gx, gy)
    return float(np.hypot(gx[inside], gy[inside]).mean())


class GraspScene:
    """One freshly built pymunk space holding the object and the fingers."""

    def __init__(self, shape: Shape, config: EnvConfig, object_pose: Sequence[float],
                 finger_positions: np.ndarray) -> None:
        """Build the space with the object at ``object_pose`` and fingers at ``finger_positions`` (N, 2)."""
        self.config = config
        self.shape = shape
        self._dt = config.sim_dt
        self._substeps = config.substeps
        self._substep_range = range(config.substeps)
        self._inv_control_dt = 1.0 / (config.sim_dt * config.substeps)
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.iterations = config.iterations
        space.collision_slop = config.collision_slop
        space.damping = 0.0 if config.table_model == "quasi_static" else 1.0

        density = config.object_mass / shape.area
        moment = sum(polygon_moment(p, density) for p in shape.parts)
        body = pymunk.Body(config.object_mass, moment)
        body.center_of_gravity = (0.0, 0.0)
        body.position = (float(object_pose[0]), float(object_pose[1]))
        body.angle = float(object_pose[2])
        polys = []
        for part in shape.parts:
            poly = pymunk.Poly(body, [tuple(map(float, v)) for v in part])
            poly.friction = config.object_friction
            poly.elasticity = 0.0
            poly.collision_type = OBJECT_COLLISION_TYPE
            polys.append(poly)
        space.add(body, *polys)
        if config.table_model == "coulomb":
            force = config.table_friction * config.object_mass * GRAVITY
            pivot = pymunk.PivotJoint(space.static_body, body, (0.0, 0.0), (0.0, 0.0))
            gear = pymunk.GearJoint(space.static_body, body, 0.0, 1.0)
            for joint, limit in ((pivot, force), (gear, force * friction_radius(shape))):
                joint.max_bias = 0.0
                joint.max_force = limit
            space.add(pivot, gear)

        self.fingers: list[pymunk.Body] = []
        for p in np.asarray(finger_positions, dtype=float):
            fb = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            fb.position = (float(p[0]), float(p[1]))
            circle = pymunk.Circle(fb, config.finger_radius)
            circle.friction = config.finger_friction
            circle.elasticity = 0.0
            circle.collision_type = FINGER_COLLISION_TYPE
            space.add(fb, circle)
            self.fingers.append(fb)
        self.space = space
        self.body = body
        self._positions = [(float(p[0]), float(p[1])) for p in np.asarray(finger_positions, dtype=float)]
        self._handles = [fb._body for fb in self.fingers]

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        del state["_handles"]  # cffi pointers; rebuilt from the unpickled bodies
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._handles = [fb._body for fb in self.fingers]

    # -----------------------------------------------------------------------------------------
    def move_fingers(self, targets: Sequence[Sequence[float]]) -> None:
        """Move every finger along a straight segment to ``targets`` (N pairs) in one control step.

        The fingers move at constant velocity for ``substeps`` pymunk steps and are then placed
        exactly on their targets (the floating-point residue of the integration is < 1e-15 m).
        """
        goals = [(float(t[0]), float(t[1])) for t in targets]
        if len(goals) != len(self.fingers):
            raise ValueError(f"expected {len(self.fingers)} finger targets, got {len(goals)}")
        self.move_fingers_unchecked(goals)

    def move_fingers_unchecked(self, goals: list[tuple[float, float]]) -> None:
        """:meth:`move_fingers` for a list of N ``(x, y)`` float tuples (no validation; hot path)."""
        inv_t = self._inv_control_dt
        dt = self._dt
        if _LIB is None or self.space._bodies_to_check:  # first step: let pymunk validate bodies
            for fb, g, p in zip(self.fingers, goals, self._positions, strict=True):
                fb.velocity = ((g[0] - p[0]) * inv_t, (g[1] - p[1]) * inv_t)
            for _ in range(self._substeps):
                self.space.step(dt)
            for fb, g in zip(self.fingers, goals, strict=True):
                fb.velocity = (0.0, 0.0)
                fb.position = g
        else:
            lib = _LIB
            set_v, set_p, step = lib.cpBodySetVelocity, lib.cpBodySetPosition, lib.cpSpaceStep
            for h, g, p in zip(self._handles, goals, self._positions, strict=True):
                set_v(h, ((g[0] - p[0]) * inv_t, (g[1] - p[1]) * inv_t))
            space = self.space._space
            for _ in self._substep_range:
                step(space, dt)
            for h, g in zip(self._handles, goals, strict=True):
                set_v(h, (0.0, 0.0))
                set_p(h, g)
        self._positions = goals

    def step_raw(self, substeps: int | None = None) -> None:
        """Only the pymunk stepping of one control step, with the same calls as :meth:`move_fingers`."""
        dt = self._dt
        if _LIB is None:
            for _ in range(substeps or self._substeps):
                self.space.step(dt)
            return
        space = self.space._space
        for _ in range(substeps or self._substeps):
            _LIB.cpSpaceStep(space, dt)

    @property
    def finger_positions(self) -> np.ndarray:
        """Finger centres (N, 2), a fresh array."""
        return np.array(self._positions)

    @property
    def finger_list(self) -> list[tuple[float, float]]:
        """Finger centres as a list of ``(x, y)`` tuples (cheap; do not mutate)."""
        return self._positions

    @property
    def object_pose(self) -> np.ndarray:
        """The object pose ``(x, y, theta)`` as a fresh float64 array (theta is not wrapped)."""
        return np.array(self.pose_tuple())

    def pose_tuple(self) -> tuple[float, float, float]:
        """The object pose as three Python floats (theta is not wrapped)."""
        b = self.body
        if _LIB is None:
            x, y = b.position
            return float(x), float(y), float(b.angle)
        p = _LIB.cpBodyGetPosition(b._body)
        return p.x, p.y, _LIB.cpBodyGetAngle(b._body)

    def contacts(self) -> tuple[int, float]:
        """Number of finger-object contact points and the largest penetration depth (m) among them."""
        found = [0, 0.0]
        lib = _LIB

        def visit(arbiter: pymunk.Arbiter) -> None:
            if lib is not None:  # direct calls: no ContactPointSet objects (~10x cheaper)
                h = arbiter._arbiter
                depths = [-lib.cpArbiterGetDepth(h, i) for i in range(lib.cpArbiterGetCount(h))]
            else:
                depths = [-pt.distance for pt in arbiter.contact_point_set.points]
            found[0] += len(depths)
            if depths and max(depths) > found[1]:
                found[1] = max(depths)

        self.body.each_arbiter(visit)
        return found[0], found[1]
