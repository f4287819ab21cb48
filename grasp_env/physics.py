"""The pymunk scene: a top-down table, one object body and kinematic disk fingers.

* The object is one dynamic body with one ``pymunk.Poly`` per convex part of the :class:`Shape`; its
  body origin is the shape's area centroid, so ``body.position`` and ``body.angle`` *are* the pose
  ``(x, y, theta)`` of the project convention (mass and moment are given explicitly, the moment
  about the origin, so the centre of gravity is exactly the origin).
* ``table_model="quasi_static"``: ``space.damping = 0`` zeroes the object's velocity at every pymunk
  step, so it moves only while a finger pushes it (no sliding, no spinning) — the model the
  certificates assume. ``"coulomb"``: the object keeps its momentum and is braked by a pivot joint
  and a gear joint to the table with ``max_bias = 0`` and bounded force ``mu m g`` / torque
  ``mu m g r_eff`` (``r_eff`` = mean distance of the area from the centroid), i.e. Coulomb friction.
* Fingers are KINEMATIC circles (infinite mass) driven by velocity: within a control step each
  moves at constant velocity along the straight segment from its position to its target, all
  fingers with one common parameter s, and ends exactly on the target. Friction lives on the shapes.

**Penetration guard.** Kinematic fingers cannot be stopped by the object, so a pinched object (two
fingers closing on it from opposite sides: it cannot get out of the way) would let them sink in and
finally pass through. A control step therefore runs as follows.

1. If every finger's exact clearance to the object exceeds its travel in this step, no finger can
   touch the object; with the quasi-static table it keeps its pose, and pymunk is not stepped.
2. Otherwise pymunk steps at least ``substeps`` times, more if a finger travels farther than
   ``max_substep_travel`` per step. Before each pymunk step the motion of every finger relative to
   the object is predicted (the object moves by its current velocity in pymunk's position update;
   the solver's position correction is bounded by ``crush_prediction_margin``). The step is
   shortened (down to ``sim_dt / max_substep_split``) until no finger that could touch the object
   moves more than ``max_substep_travel`` relative to it, so no contact is skipped. With
   ``substep_growth`` set, a step is at most that many times longer than the previous one:
   Chipmunk warm-starts each contact with its last impulse times the ratio of the step lengths,
   and after a shortened step an unlimited ratio inflates the warm start of a multi-finger contact
   step after step (the object's velocity reaches absurd values, the guard holds it, the next step
   is short again) until the guard stops the hand although the plan is feasible.
3. A running lower bound on every finger's clearance (the signed distance is 1-Lipschitz in the
   finger's body-frame position) is refreshed by an exact evaluation at the predicted
   configuration whenever it drops below ``-crush_penetration``. If the exact prediction is still
   deeper, the pymunk step is refused: the fingers stop where they are, :attr:`GraspScene.crushed`
   is set (the environment terminates the episode with ``info["crushed"]``), and no finger ever
   penetrates deeper than ``crush_penetration`` (up to the margin).

Penetration is measured exactly: the signed distance of the finger centre to the object polygon
(Chipmunk's point query per convex part outside the object, :class:`ShapeDistance` inside) minus
the radius. The space is rebuilt at every reset: pymunk replays bit-identically only from a fresh
space.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pymunk

from certifier.geometry import Shape
from certifier.geometry.distance import ShapeDistance
from certifier.geometry.primitives import unrotate_xy
from grasp_env.config import GRAVITY, EnvConfig

OBJECT_COLLISION_TYPE = 1
FINGER_COLLISION_TYPE = 2
#: Grid resolution (points per axis over the bounding box) for the friction radius integral.
FRICTION_RADIUS_GRID = 64
#: Fraction of the control step below which the remaining time is rounding residue.
_TIME_EPS = 1e-12
#: A pymunk step that moves a finger too fast relative to the object is shortened in proportion,
#: times this factor (the motion is not exactly linear in the step length under rotation), at most
#: this many times.
_SHORTEN_FACTOR = 0.9
_SHORTEN_TRIES = 4
#: Smallest finger clearance (m) at which pymunk can hold a finger-object contact point; above it
#: :meth:`GraspScene.contacts` skips the arbiter walk.
CONTACT_FREE_CLEARANCE = 1e-6


def _chipmunk():
    """pymunk's cffi library and ffi: direct Chipmunk calls skip pymunk's Python bookkeeping per
    ``Space.step`` and give the point queries and body states of the penetration guard."""
    try:
        from pymunk._chipmunk import ffi, lib
    except ImportError as exc:  # pragma: no cover - depends on the pymunk build
        raise ImportError("grasp_env needs pymunk>=7 with its cffi module pymunk._chipmunk") from exc
    return lib, ffi


_LIB, _FFI = _chipmunk()


def polygon_moment(vertices: np.ndarray, density: float) -> float:
    """Moment of inertia (kg m^2) about the origin of a uniform convex polygon of areal ``density``
    (pymunk's ``moment_for_poly`` and ``area_for_poly``)."""
    pts = [(float(x), float(y)) for x, y in vertices]
    return float(pymunk.moment_for_poly(density * pymunk.area_for_poly(pts), pts))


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
        self._control_dt = config.control_dt
        self._quasi_static = config.table_model == "quasi_static"
        self._radius = config.finger_radius
        self._max_rel = config.max_substep_travel
        self._min_dt = config.sim_dt / config.max_substep_split
        self._crush = config.crush_penetration
        self._margin = config.crush_prediction_margin
        self._growth = config.substep_growth
        self._last_dt = 0.0  # length of the last pymunk step (Chipmunk's prev_dt)
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.iterations = config.iterations
        space.collision_slop = config.collision_slop
        space.damping = 0.0 if self._quasi_static else 1.0

        density = config.object_mass / shape.area
        # overlapping parts (an "overlapping" shape JSON) would count their overlap twice: use the union
        moment = (density * shape.polar_moment_of_area if shape.overlapping
                  else sum(polygon_moment(p, density) for p in shape.parts))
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
        self._polys = polys
        self._distance = ShapeDistance(shape)
        self._positions = [(float(p[0]), float(p[1])) for p in np.asarray(finger_positions, dtype=float)]
        self._bind_handles()
        #: Whether the last :meth:`move_fingers` stopped the hand because a finger would have
        #: penetrated the object deeper than ``crush_penetration`` (see the module docstring).
        self.crushed = False
        #: The penetration (m, with the prediction margin) the refused pymunk step would have caused.
        self.crush_depth = 0.0
        self._clearance = self._exact_clearances()

    def _bind_handles(self) -> None:
        """cffi pointers of the bodies and shapes (not picklable; rebuilt after unpickling)."""
        self._handles = [fb._body for fb in self.fingers]
        self._object = self.body._body
        self._poly_handles = [p._shape for p in self._polys]
        self._query_info = _FFI.new("cpPointQueryInfo *")

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        for key in ("_handles", "_object", "_poly_handles", "_query_info"):
            del state[key]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind_handles()

    # -----------------------------------------------------------------------------------------
    def _point_distance(self, qx: float, qy: float) -> float:
        """Exact signed distance (m) from the world point to the object at its current pose.

        Outside every convex part this is the smallest part distance (Chipmunk's point query);
        inside a part it is the distance to the outer boundary of the union (negative).
        """
        info, q = self._query_info, (qx, qy)
        d = min(_LIB.cpShapePointQuery(h, q, info) for h in self._poly_handles)
        if d < 0.0:
            pose = np.array([self.pose_tuple()])
            d = float(self._distance.signed_distance(pose, np.array([q]))[0, 0])
        return d

    def _exact_clearances(self) -> list[float]:
        """Per finger: signed distance of its centre to the object minus the finger radius (m)."""
        r = self._radius
        return [self._point_distance(px, py) - r for px, py in self._positions]

    def _space_step(self, dt: float) -> None:
        self._last_dt = dt
        if self.space._bodies_to_check:  # first step: let pymunk validate the bodies
            self.space.step(dt)
        else:
            _LIB.cpSpaceStep(self.space._space, dt)

    def move_fingers(self, targets: Sequence[Sequence[float]]) -> bool:
        """Move every finger along a straight segment to ``targets`` (N pairs) in one control step.

        Returns whether the hand was stopped short of the targets by the crush guard (then
        :attr:`crushed` is set and the fingers stay where they stopped); see the module docstring.
        """
        goals = [(float(t[0]), float(t[1])) for t in targets]
        if len(goals) != len(self.fingers):
            raise ValueError(f"expected {len(self.fingers)} finger targets, got {len(goals)}")
        if not all(math.isfinite(v) for g in goals for v in g):
            raise ValueError("finger targets must be finite")
        return self.move_fingers_unchecked(goals)

    def move_fingers_unchecked(self, goals: list[tuple[float, float]]) -> bool:
        """:meth:`move_fingers` for a list of N finite ``(x, y)`` float tuples (no validation; hot path)."""
        lib = _LIB
        starts = self._positions
        travel = [math.hypot(g[0] - p[0], g[1] - p[1]) for g, p in zip(goals, starts, strict=True)]
        self.crushed, self.crush_depth = False, 0.0
        if self._quasi_static and all(c > t for c, t in zip(self._clearance, travel, strict=True)):
            # No finger can reach the object (its clearance exceeds its travel) and the object keeps
            # no velocity: the pymunk steps would leave it where it is.
            lib.cpBodySetVelocity(self._object, (0.0, 0.0))
            lib.cpBodySetAngularVelocity(self._object, 0.0)
            for h, g in zip(self._handles, goals, strict=True):
                lib.cpBodySetPosition(h, g)
            self._positions = goals
            self._clearance = self._exact_clearances()
            return False
        if not self._guarded_steps(goals, travel):
            for h, g in zip(self._handles, goals, strict=True):
                lib.cpBodySetVelocity(h, (0.0, 0.0))
                lib.cpBodySetPosition(h, g)
            self._positions = goals
        self._clearance = self._exact_clearances()
        return self.crushed

    def _guarded_steps(self, goals: list[tuple[float, float]], travel: list[float]) -> bool:
        """The pymunk steps of one control step under the crush guard; True if the guard stopped them.

        Before every pymunk step the motion of each finger relative to the object over that step is
        predicted from the object's current velocity (in pymunk's position update the object moves
        by exactly that velocity; the solver's position correction is covered by
        ``crush_prediction_margin``). The step is shortened until no finger that could touch the
        object moves more than ``max_substep_travel`` relative to it. If some finger would still end
        deeper than ``crush_penetration``, or the object moves too fast for the shortest allowed
        step (a solver blow-up of a jammed object), the object is held for this step (its velocity
        zeroed: a pinched object's solver velocity is not a motion it can make); if the fingers' own
        motion alone would crush it, the step is refused and the hand stops (:attr:`crushed`).
        """
        lib = _LIB
        T = self._control_dt
        n = max(self._substeps, math.ceil(max(travel) / self._max_rel))
        dt_nom = T / n
        vel = [((g[0] - p[0]) / T, (g[1] - p[1]) / T) for g, p in zip(goals, self._positions, strict=True)]
        for h, v in zip(self._handles, vel, strict=True):
            lib.cpBodySetVelocity(h, v)
        pos = [list(p) for p in self._positions]
        bound = list(self._clearance)  # lower bounds on the clearances after the last pymunk step
        ob = self._object
        growth = self._growth
        remaining = T
        while remaining > _TIME_EPS * T:
            dt = dt_nom if dt_nom < remaining else remaining
            if growth and self._last_dt and dt > growth * self._last_dt:
                dt = growth * self._last_dt
            p, v = lib.cpBodyGetPosition(ob), lib.cpBodyGetVelocity(ob)
            state = (p.x, p.y, lib.cpBodyGetAngle(ob), v.x, v.y, lib.cpBodyGetAngularVelocity(ob))
            dt, new_bound = self._plan(state, pos, vel, bound, dt)
            if new_bound is None:  # the object's own motion would crush a finger: hold it
                lib.cpBodySetVelocity(ob, (0.0, 0.0))
                lib.cpBodySetAngularVelocity(ob, 0.0)
                dt, new_bound = self._plan((*state[:3], 0.0, 0.0, 0.0), pos, vel, bound, dt)
                if new_bound is None:
                    self._stop()
                    return True
            bound = new_bound
            self._space_step(dt)
            remaining -= dt
            for q, (ux, uy) in zip(pos, vel, strict=True):
                q[0] += ux * dt
                q[1] += uy * dt
        return False

    def _plan(self, state: tuple[float, ...], pos: list[list[float]], vel: list[tuple[float, float]],
              bound: list[float], dt: float) -> tuple[float, list[float] | None]:
        """Length of the next pymunk step and the fingers' clearance bounds after it; ``None`` instead
        of the bounds if some finger would penetrate deeper than ``crush_penetration``
        (:attr:`crush_depth` says how deep) or would still move more than ``max_substep_travel``
        relative to the object in the shortest allowed step.

        ``state`` is the object's pose and velocity, ``pos``/``vel`` the fingers' positions and
        velocities, ``bound`` lower bounds on their clearances now. A finger at ``p`` moving at ``u``
        against the object at ``x`` moving at ``(v, w)`` moves in the body frame by at most
        ``|u - v| dt + |w| dt |p - x|`` (``|I - R(phi)| <= |phi|``).
        """
        x, y, _, vx, vy, w = state
        margin, max_rel, min_dt, crush = self._margin, self._max_rel, self._min_dt, -self._crush
        spin = abs(w)
        arms = [math.hypot(px - x, py - y) for px, py in pos] if spin else None
        for _ in range(_SHORTEN_TRIES):
            moves, fastest = [], 0.0
            for i, ((ux, uy), lb) in enumerate(zip(vel, bound, strict=True)):
                move = math.hypot((ux - vx) * dt, (uy - vy) * dt)
                if spin:
                    move += spin * dt * arms[i]
                moves.append(move)
                if lb - move - margin < 0.0 and move > fastest:  # may touch within this step
                    fastest = move
            if fastest <= max_rel or dt <= min_dt:
                break
            dt = max(_SHORTEN_FACTOR * dt * max_rel / fastest, min_dt)
        if fastest > max_rel:  # the object moves too fast to simulate safely (a solver blow-up)
            return dt, None
        out = []
        for (px, py), (ux, uy), move, lb in zip(pos, vel, moves, bound, strict=True):
            lb = lb - move - margin  # the signed distance is 1-Lipschitz in the body-frame position
            if lb < crush:
                # Not enough: evaluate exactly the relative configuration after the step, with the
                # object at its current placement: q = x + R(-w dt) (p' - x').
                ex, ey = px + (ux - vx) * dt - x, py + (uy - vy) * dt - y
                if spin:
                    ex, ey = unrotate_xy(ex, ey, w * dt)
                lb = self._point_distance(x + ex, y + ey) - self._radius - margin
                if lb < crush:
                    self.crush_depth = -lb
                    return dt, None
            out.append(lb)
        return dt, out

    def _stop(self) -> None:
        """Stop the hand where it is (crush guard)."""
        lib = _LIB
        positions = []
        for h in self._handles:
            lib.cpBodySetVelocity(h, (0.0, 0.0))
            p = lib.cpBodyGetPosition(h)
            positions.append((p.x, p.y))
        self._positions = positions
        self.crushed = True

    def step_raw(self, substeps: int | None = None) -> None:
        """Only pymunk steps of the nominal length (no finger motion, no crush guard; for tests)."""
        for _ in range(substeps or self._substeps):
            self._space_step(self._dt)
        self._clearance = self._exact_clearances()

    @property
    def finger_positions(self) -> np.ndarray:
        """Finger centres (N, 2), a fresh array."""
        return np.array(self._positions)

    @property
    def finger_list(self) -> list[tuple[float, float]]:
        """Finger centres as a list of ``(x, y)`` tuples (cheap; do not mutate)."""
        return self._positions

    @property
    def clearances(self) -> list[float]:
        """Per finger, the exact signed distance of its centre to the object minus its radius (m):
        negative is penetration. Measured after every control step (do not mutate)."""
        return self._clearance

    def penetration(self) -> float:
        """The deepest finger penetration into the object (m, 0 when no finger overlaps it), exact."""
        return max(0.0, -min(self._clearance))

    @property
    def object_pose(self) -> np.ndarray:
        """The object pose ``(x, y, theta)`` as a fresh float64 array (theta is not wrapped)."""
        return np.array(self.pose_tuple())

    def pose_tuple(self) -> tuple[float, float, float]:
        """The object pose as three Python floats (theta is not wrapped)."""
        p = _LIB.cpBodyGetPosition(self._object)
        return p.x, p.y, _LIB.cpBodyGetAngle(self._object)

    def contacts(self) -> int:
        """Number of finger-object contact points of pymunk's last collision pass."""
        if min(self._clearance) > CONTACT_FREE_CLEARANCE:
            return 0
        found = [0]
        lib = _LIB

        def visit(arbiter: pymunk.Arbiter) -> None:
            found[0] += lib.cpArbiterGetCount(arbiter._arbiter)

        self.body.each_arbiter(visit)
        return found[0]
