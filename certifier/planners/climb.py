"""Volume climb: walk a certified plan's start outward one finger move at a time, judged by the verifier.

The backward growth (:mod:`certifier.planners.growth`) backs every finger off along a fixed
direction and stops at the first back-off that opens an escape; the cage-first planner
(:mod:`certifier.planners.cagefirst`) jumps to a far start cage and must connect to it. This
planner walks instead, in rounds. From a certified plan's first waypoint ``p_0`` a static hill
climb moves one finger at a time by ``h·d`` (one of ``directions`` unit vectors ``d``, ``h`` from
``steps``, halved when no move gains), keeping a move when it raises the key (robust, volume) of the
new placement: *volume* is that of the caged component of the nominal pose with the static fingers
(:func:`certifier.verify.plan.start_set`, the largest certified initial set a plan starting there
can have), *robust* says whether that component stays bounded with every finger eroded by
``robust_margin`` (the verifier's motion windows erode the fingers by half their motion, and a
cage whose gaps are that tight leaks while a finger moves). The walk ``p_0, p_1, …, p_K`` is then
run backwards as a plan prefix: ``p_k, p_{k-1}, …, p_0`` and the seed plan after it (the finger
moved last in the walk closes first, the others hold the cage; collinear moves of one finger are
one segment, :func:`merge_collinear`). The verifier judges the prefixes, ``k`` bisected between
the last certified one and ``K``; the largest certified set becomes the seed of the next round.
A round whose first move does not certify bans that move (finger and direction) at that start
and walks again (``retries``).

The *objective* (``ClimbOptions.objective``) is what the climb raises, for the static screen and
for the certified sets alike: ``"volume"`` (the default, above) or ``"box"``: the largest scale
``s`` such that the set contains ``s·box`` (:func:`certifier.uncertainty.max_box_scale`; ``box``
from the options, else the request's uncertainty), ties broken by the volume. A move or a plan
gains when its score (scale, volume) beats the current one: a larger scale, or the same scale and
``min_gain`` more volume.

Options that restrict or widen the static moves (defaults: off): ``max_volume_ratio`` skips a move
whose caged component grows past that multiple of the current one, ``max_theta`` one whose
component reaches beyond that orientation, and ``joint_moves`` also moves every finger at once
(radially out, in, or turned 90° either way), the only kind of move that can widen a box bounded
on every side alike.

The static score is only a screen: a start whose caged component is large may still let the object
escape while the fingers close, wedge or crush it; nothing here is a certificate. Every proposed
plan is judged by the verifier, and the search keeps what it certifies.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from certifier.geometry import Shape
from certifier.planners.base import Candidate, PlanRequest, Proposals, capped
from certifier.planners.cagefirst import STILL, CloseOrder, failing_segment, postpone, staged
from certifier.pose_set import SlicedPoseSet
from certifier.uncertainty import max_box_scale, set_size
from certifier.verify.plan import start_set
from certifier.verify.types import VerifierConfig

#: The objectives of :class:`ClimbOptions`.
OBJECTIVES = ("volume", "box")
#: A score: (volume,) for the volume objective, (box scale, volume) for the box objective
#: (m²·rad; scale -1: not even the nominal pose), compared lexicographically.
Score = tuple[float, ...]


@dataclass(frozen=True)
class ClimbOptions:
    """Moves, budget and screen of :class:`VolumeClimbPlanner` (metres)."""

    #: Finger step sizes of the static walk, largest first (the next when no move of one gains).
    steps: tuple[float, ...] = (3e-3, 1.5e-3, 0.75e-3)
    #: Move directions per finger: unit vectors at angles 2πk/directions.
    directions: int = 8
    #: Least relative gain of the static caged volume for a move of a robust walk to be kept.
    min_gain: float = 0.005
    #: Moves of one static walk at most (the prefix has at most this many segments).
    max_walk: int = 12
    #: Rounds (each walks from the last certified start) and walks per round after a failed one.
    rounds: int = 3
    retries: int = 1
    #: Largest distance of a finger from the nominal pose's origin (keeps the fingers in the workspace).
    max_radius: float = 0.12
    #: Finger erosion of the robustness key (None: volume only).
    robust_margin: float | None = 0.55e-3
    #: Seeds climbed (the given plans the verifier certifies, the largest set first).
    max_seeds: int = 1
    #: One-finger-at-a-time orders tried per prefix after its walk order (0: the walk order only).
    orders: int = 3
    #: After the walks: verified single moves kept at most (0: none), and the best-ranked moves
    #: proposed per step size before it halves.
    stepwise_moves: int = 20
    tries: int = 4
    #: Most candidates proposed (seeds included).
    max_candidates: int = 200
    #: What the climb raises (module docstring): "volume" or "box".
    objective: str = "volume"
    #: Half-widths (m, m, rad) of the box objective's box (None: the request's uncertainty).
    box: tuple[float, float, float] | None = None
    #: Largest static volume of a move's start, as a multiple of the current start's (None: any).
    #: A move that takes in much new set is one the closing fingers must carry to the old start.
    max_volume_ratio: float | None = None
    #: Also move every finger at once by the step, along its outward radial direction turned by
    #: 0, 90, 180 or 270° (move (-1, k)): a set whose box is bounded on every side alike (a symmetric
    #: cage) gains no box scale from one finger's move.
    joint_moves: bool = False
    #: Largest finger motion (metres) of one verifier motion window for the climb's candidates (None:
    #: the seed's). Finer windows erode the fingers less (sound: they only tighten the
    #: over-approximation) and turn escape-boundary UNKNOWNs into verdicts, at more windows' cost.
    motion_step: float | None = None
    #: Largest |θ| (radians) a move's static caged component may reach (None: any): poses turned
    #: beyond the seed's certified range are ones its plan was never shown to carry.
    max_theta: float | None = None

    def __post_init__(self) -> None:
        steps = list(self.steps)
        if not steps or any(not s > 0 for s in steps) or steps != sorted(steps, reverse=True):
            raise ValueError(f"ClimbOptions: steps must be positive and decreasing, got {self.steps}")
        counts = (self.directions, self.max_walk, self.rounds, self.max_seeds, self.max_candidates,
                  self.tries)
        if min(counts) < 1 or min(self.retries, self.orders, self.stepwise_moves) < 0:
            raise ValueError("ClimbOptions: directions, max_walk, rounds, max_seeds, max_candidates, "
                             "tries must be >= 1; retries, orders, stepwise_moves >= 0")
        if not self.min_gain >= 0 or not self.max_radius > 0:
            raise ValueError("ClimbOptions: need min_gain >= 0 and max_radius > 0")
        if self.objective not in OBJECTIVES:
            raise ValueError(f"ClimbOptions: objective must be one of {OBJECTIVES}, got {self.objective!r}")
        box = self.box
        if box is not None and (len(box) != 3 or not all(math.isfinite(v) and v >= 0 for v in box)
                                or not max(box) > 0):
            raise ValueError(f"ClimbOptions: box must be 3 finite half-widths >= 0, not all 0, got {box}")
        if self.max_volume_ratio is not None and not self.max_volume_ratio > 1:
            raise ValueError(f"ClimbOptions: max_volume_ratio must be > 1 or None, got "
                             f"{self.max_volume_ratio}")
        if self.motion_step is not None and not self.motion_step > 0:
            raise ValueError(f"ClimbOptions: motion_step must be positive or None, got {self.motion_step}")
        if self.max_theta is not None and not self.max_theta > 0:
            raise ValueError(f"ClimbOptions: max_theta must be positive or None, got {self.max_theta}")
        if self.robust_margin is not None and not self.robust_margin > 0:
            raise ValueError(f"ClimbOptions: robust_margin must be positive or None, got "
                             f"{self.robust_margin}")


@dataclass(frozen=True)
class Walk:
    """A static walk: placements ``p_0 … p_K`` (K+1, N, 2), the (finger, direction) of each move,
    and each placement's static caged volume (m²·rad), robustness and score (empty: the volumes)."""

    placements: np.ndarray
    moves: tuple[tuple[int, int], ...]
    volumes: tuple[float, ...]
    robust: tuple[bool, ...]
    scores: tuple[Score, ...] = ()

    def score(self, k: int) -> Score:
        """Placement ``k``'s static score."""
        return self.scores[k] if self.scores else (self.volumes[k],)


class VolumeClimbPlanner:
    """Walks a certified plan's start outward one finger move at a time (module docstring)."""

    name = "climb"

    def __init__(self, seeds: list[Candidate], options: ClimbOptions = ClimbOptions()) -> None:
        """``seeds``: plans to climb from (each is proposed first; only a certified one is climbed)."""
        self.seeds, self.options = list(seeds), options
        #: Set by the search: a :func:`time.perf_counter` time past which no walk is started or extended.
        self.deadline: float | None = None
        #: What the planner found (for the search's notes).
        self.notes: list[str] = []
        #: Per round: (walk length K, prefix length certified (0: none), certified volume m²·rad).
        self.rounds: list[tuple[int, int, float]] = []
        #: Every prefix proposed: (round (-1: a verified single move), k, certified volume or None,
        #: failure summary).
        self.log: list[tuple[int, int, float | None, str]] = []
        #: Verified single moves kept after the walks.
        self.steps_taken = 0
        self._options = options
        #: The climb's best certified plan by its objective and that plan's score (the seed climbed
        #: when nothing beat it; None before a seed is certified). The search keeps its own best.
        self.best: tuple[Candidate, Score] | None = None

    def propose(self, shape: Shape, request: PlanRequest) -> Proposals:
        """The seeds, then the rounds from the largest certified one (module docstring); at most
        ``options.max_candidates`` candidates in all. The box objective needs ``options.box`` or
        the request's uncertainty (ValueError)."""
        o = self.options
        if o.objective == "box" and o.box is None:
            if request.uncertainty is None:
                raise ValueError("VolumeClimbPlanner: the box objective needs options.box or a request "
                                 "uncertainty")
            o = replace(o, box=request.uncertainty.half_widths)
        self._options = o
        return capped(self._propose(shape, request, o), o.max_candidates)

    def _propose(self, shape: Shape, request: PlanRequest, o: ClimbOptions) -> Proposals:
        certified: list[tuple[Score, int, Candidate]] = []
        fitting = [c for c in self.seeds if np.asarray(c.waypoints).shape[1] == request.n_fingers]
        for k, seed in enumerate(fitting):
            score = _score((yield seed), o)
            if score is not None:
                certified.append((score, k, seed))
        certified.sort(key=lambda t: t[1])
        certified.sort(key=lambda t: t[0], reverse=True)  # stable: the best score, then the given order
        for score, _, seed in certified[: o.max_seeds]:
            yield from self._climb(shape, request.finger_radius, seed, score, o)

    def _late(self) -> bool:
        return self.deadline is not None and time.perf_counter() > self.deadline

    def _keep(self, cand: Candidate, score: Score) -> None:
        if self.best is None or gains(score, self.best[1], 0.0):
            self.best = (cand, score)

    def _climb(self, shape: Shape, radius: float, seed: Candidate, score: Score,
               o: ClimbOptions) -> Proposals:
        config = seed.verifier or VerifierConfig()
        plan = np.asarray(seed.waypoints, dtype=float)
        self._keep(seed, score)
        for rnd in range(o.rounds):
            banned: set[tuple[int, int]] = set()
            won = False
            for _ in range(o.retries + 1):
                if self._late():
                    break
                walk = static_walk(shape, plan[0], radius, config, o, banned, self._late)
                if len(walk.moves) == 0:
                    break
                lo, hi, best = 0, len(walk.moves), None  # prefix 0 (the plan itself) is certified
                k = hi
                if self._late():
                    break  # the walk ran out of time: nothing judged, nothing to record
                while lo < hi and not self._late():
                    won_k = yield from self._prefix(seed, plan, walk, rnd, k, score, o)
                    if won_k is not None:
                        lo, best = k, won_k
                    else:
                        hi = k - 1
                    k = max(lo + 1, (lo + hi + 1) // 2) if lo < hi else lo
                if best is not None:
                    plan, score, won = best[0], best[1], True
                    self.rounds.append((len(walk.moves), lo, score[-1]))
                    break
                self.rounds.append((len(walk.moves), 0, score[-1]))
                banned.add(walk.moves[0])  # the first move itself did not certify: walk without it
            if not won:
                break
        score = yield from self._stepwise(shape, radius, config, seed, plan, score, o)
        box = "" if len(score) == 1 else f", box scale {score[0]:.4g}"
        self.notes.append(f"climb: {len(self.rounds)} walks, {self.steps_taken} verified single moves, "
                          f"certified volume {score[-1] * 1e6:.4g} mm²·rad{box}")

    def _stepwise(self, shape: Shape, radius: float, config: VerifierConfig, seed: Candidate,
                  plan: np.ndarray, score: Score, o: ClimbOptions):  # noqa: ANN202 - generator: the final score
        """After the walks: single moves of the start, each judged by the verifier at once (the
        ``tries`` best by static key (robust, score) among those whose static score gains
        ``min_gain`` over the certified one); the first certified better is kept, else the step halves."""
        level = 0
        while level < len(o.steps) and self.steps_taken < o.stepwise_moves and not self._late():
            ranked = ranked_moves(shape, plan[0], radius, config, o, o.steps[level], score, self._late)
            won = False
            gaining = [m for m in ranked if gains(m[0][1:], score, o.min_gain)]
            for key, f, _ in gaining[: o.tries]:
                head = merge_collinear(np.stack([f, *plan[:2]]))
                w = np.concatenate([head, plan[2:]])
                cand = self._candidate(seed, w, -1, self.steps_taken + 1, key[-1], "single")
                result = yield cand
                new = _score(result, o)
                why = "" if result is None or new is not None else result.failure_summary()
                self.log.append((-1, 1, None if new is None else new[-1], why))
                if new is not None and gains(new, score, 0.0):
                    plan, score, won = w, new, True
                    self._keep(cand, new)
                    self.steps_taken += 1
                    break
            if not won:
                level += 1
        return score

    def _prefix(self, seed: Candidate, plan: np.ndarray, walk: Walk, rnd: int, k: int,
                score: Score, o: ClimbOptions):  # noqa: ANN202 - generator: (waypoints, score) or None
        """The walk's prefix ``k`` run backwards, then (``orders``) each finger straight from ``p_k``
        back to ``p_0`` one at a time, the longest travel first and the finger of a failing segment
        moved last in the next order; the first certified plan better than ``score``, or None."""
        start, end = walk.placements[k], walk.placements[0]
        travel = np.linalg.norm(start - end, axis=1)
        moving = [int(i) for i in np.argsort(-travel) if travel[i] > STILL]
        order = (CloseOrder([(i,) for i in moving], o.orders)
                 if len(moving) > 1 and o.orders else None)
        schedules: list[tuple[str, np.ndarray]] = [("walk", merge_collinear(walk.placements[: k + 1][::-1]))]
        while True:
            name, prefix = schedules.pop(0)
            w = np.concatenate([prefix, plan[1:]])
            cand = self._candidate(seed, w, rnd, k, walk.score(k)[-1], name)
            result = yield cand
            new = _score(result, o)
            why = "" if result is None or new is not None else result.failure_summary()
            self.log.append((rnd, k, None if new is None else new[-1], why))
            if new is not None and gains(new, score, 0.0):
                self._keep(cand, new)
                return w, new
            if name != "walk":
                seg = failing_segment(result)
                if seg is None or seg >= len(prefix) - 1:
                    return None  # the seed's part failed: another order does not help
                order = postpone(order, seg, len(prefix) - 1)
            if order is None:
                return None
            schedules.append(("-".join(str(g[0]) for g in order.groups), staged(start, end, order)))

    def _candidate(self, seed: Candidate, w: np.ndarray, rnd: int, k: int, static: float,
                   schedule: str = "walk") -> Candidate:
        params: dict[str, Any] = {**seed.params, "climb_round": rnd, "climb_moves": k,
                                  "climb_order": schedule,
                                  "climb_static_mm2rad": round(static * 1e6, 2)}
        verifier = seed.verifier
        step = self._options.motion_step
        if step is not None:
            verifier = replace(verifier or VerifierConfig(), motion_step=step)
            params["motion_step_mm"] = step * 1e3
        return Candidate(w, f"{seed.planner}+climb", params, seed.goal_contacts, seed.theta_schedule,
                         seed.limit_rule, verifier)


def gains(new: Score, old: Score, min_gain: float) -> bool:
    """Whether score ``new`` beats ``old``: a larger box scale, or the same (none) and more than
    ``min_gain`` relative volume."""
    if new[:-1] != old[:-1]:
        return new[:-1] > old[:-1]
    return new[-1] > (1 + min_gain) * old[-1]


def set_score(pose_set: SlicedPoseSet | None, options: ClimbOptions = ClimbOptions()) -> Score | None:
    """The score of ``pose_set`` under ``options.objective`` (module docstring; the box objective
    needs ``options.box``); None for no set."""
    size = set_size(pose_set)
    if size is None:
        return None
    if options.objective == "volume":
        return (size.volume,)
    if options.box is None:
        raise ValueError("set_score: the box objective needs options.box")
    s = max_box_scale(pose_set, options.box)
    return (-1.0 if s is None else s, size.volume)


def static_walk(shape: Shape, start: np.ndarray, radius: float, config: VerifierConfig,
                options: ClimbOptions = ClimbOptions(), banned: set[tuple[int, int]] | None = None,
                late: Any = None) -> Walk:
    """The static hill climb of the module docstring from ``start`` (N, 2): steepest ascent of the key
    (robust, score) over single-finger moves; ``banned`` (finger, direction) pairs are not taken
    as the first move; ``late()`` (optional) stops the walk early."""
    o = options
    cur = np.asarray(start, dtype=float).copy()
    s0 = static_score(shape, cur, radius, config, o)
    if s0 is None:
        raise ValueError("static_walk: the start does not cage the object")
    placements, moves, scores = [cur.copy()], [], [s0]
    robust = [_robust(shape, cur, radius, config, o)]
    level = 0
    while level < len(o.steps) and len(moves) < o.max_walk and not (late is not None and late()):
        ranked = ranked_moves(shape, cur, radius, config, o, o.steps[level], scores[-1], late,
                              banned if not moves else None, robust[-1])
        if not ranked:
            level += 1
            continue
        key, cur, mv = ranked[0]
        placements.append(cur.copy())
        moves.append(mv)
        scores.append(tuple(key[1:]))
        robust.append(key[0])
    return Walk(np.stack(placements), tuple(moves), tuple(s[-1] for s in scores), tuple(robust),
                tuple(scores))


def ranked_moves(shape: Shape, start: np.ndarray, radius: float, config: VerifierConfig,
                 options: ClimbOptions, step: float, score: Score, late: Any = None,
                 banned: set[tuple[int, int]] | None = None, robust_only: bool = False,
                 ) -> list[tuple[tuple, np.ndarray, tuple[int, int]]]:
    """The moves of ``start`` by ``step`` (one finger's; with ``joint_moves`` also every finger's)
    that raise the key (robust, score) over a start of static score ``score``: robust moves that
    gain (:func:`gains`, ``min_gain``), and unless ``robust_only`` also moves that only gain or only
    become robust; best key first, each as
    ((robust, *score), fingers, (finger, direction)). ``banned`` (finger, direction) pairs and moves
    past ``max_volume_ratio`` or ``max_theta`` are skipped."""
    o = options
    out = []
    for f, (i, k) in _moves(start, step, o):
        if (late is not None and late()) or (banned and (i, k) in banned):
            continue
        moved = np.any(f != start, axis=1)
        if float(np.max(np.linalg.norm(f[moved], axis=1), initial=0.0)) > o.max_radius:
            continue
        pose_set = _static_set(shape, f, radius, config)
        v = None if pose_set is None else set_score(pose_set, o)
        if v is None or (o.max_volume_ratio is not None and v[-1] > o.max_volume_ratio * score[-1]):
            continue
        if o.max_theta is not None and max(abs(t) for t in pose_set.theta_range) > o.max_theta:
            continue
        gain = gains(v, score, o.min_gain)
        if robust_only and not gain:
            continue
        r = _robust(shape, f, radius, config, o)
        if (robust_only and not r) or not (gain or r):
            continue
        out.append(((r, *v), f, (i, k)))
    out.sort(key=lambda t: t[0], reverse=True)
    return out


def _moves(start: np.ndarray, step: float, o: ClimbOptions):  # noqa: ANN202 - generator
    """(fingers, (finger, direction)) of every move of ``start`` by ``step``: each finger along each
    of ``directions`` unit vectors, then (``joint_moves``) all fingers at once (finger -1)."""
    start = np.asarray(start, dtype=float)
    for i in range(len(start)):
        for k, d in enumerate(unit_directions(o.directions)):
            f = start.copy()
            f[i] = f[i] + step * d
            yield f, (i, k)
    if o.joint_moves:
        norms = np.linalg.norm(start, axis=1, keepdims=True)
        radial = start / np.where(norms > 0, norms, 1.0)
        for k, (c, s) in enumerate(((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))):
            turned = np.stack([c * radial[:, 0] - s * radial[:, 1],
                               s * radial[:, 0] + c * radial[:, 1]], axis=1)
            yield start + step * turned, (-1, k)


def _robust(shape: Shape, fingers: np.ndarray, radius: float, config: VerifierConfig,
            o: ClimbOptions) -> bool:
    if o.robust_margin is None:
        return True
    return static_volume(shape, fingers, max(radius - o.robust_margin, 0.0), config) is not None


def unit_directions(n: int) -> np.ndarray:
    """``n`` unit vectors (n, 2) at angles 2πk/n."""
    a = 2 * math.pi * np.arange(n) / n
    return np.stack([np.cos(a), np.sin(a)], axis=1)


def merge_collinear(waypoints: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """``waypoints`` (T+1, N, 2) without the interior waypoints where every finger goes straight on:
    ``w[t] = w[t-1] + a·(w[t+1] - w[t-1])`` with one ``a`` in (0, 1) for all fingers (the finger
    paths and their common timing are the same straight segment)."""
    w = [np.asarray(p, dtype=float) for p in np.asarray(waypoints, dtype=float)]
    out = [w[0]]
    for t in range(1, len(w) - 1):
        a, b, c = out[-1], w[t], w[t + 1]
        full, part = c - a, b - a
        n2 = float(np.sum(full * full))
        alpha = float(np.sum(part * full)) / n2 if n2 > 0 else -1.0
        if 0 < alpha < 1 and float(np.max(np.abs(part - alpha * full))) <= tol:
            continue
        out.append(b)
    out.append(w[-1])
    return np.stack(out)


def static_volume(shape: Shape, fingers: np.ndarray, radius: float, config: VerifierConfig) -> float | None:
    """Volume (m²·rad) of the caged component of the nominal pose with the static ``fingers``
    (:func:`certifier.verify.plan.start_set`); None when the object is not caged there."""
    score = static_score(shape, fingers, radius, config)
    return None if score is None else score[-1]


def static_score(shape: Shape, fingers: np.ndarray, radius: float, config: VerifierConfig,
                 options: ClimbOptions = ClimbOptions()) -> Score | None:
    """The score (:func:`set_score`) of the caged component of the nominal pose with the static
    ``fingers`` (:func:`certifier.verify.plan.start_set`); None when the object is not caged there."""
    pose_set = _static_set(shape, fingers, radius, config)
    return None if pose_set is None else set_score(pose_set, options)


def _static_set(shape: Shape, fingers: np.ndarray, radius: float,
                config: VerifierConfig) -> SlicedPoseSet | None:
    verdict, pose_set = start_set(shape, fingers, radius, config)
    return None if verdict is not None else pose_set


def _score(result: Any, options: ClimbOptions) -> Score | None:
    """The score of a verification result's certified set (None: not certified)."""
    if result is None or not result.is_certified:
        return None
    return set_score(result.initial_set, options)


__all__ = ["OBJECTIVES", "ClimbOptions", "Score", "VolumeClimbPlanner", "Walk", "gains", "merge_collinear",
           "ranked_moves", "set_score", "static_score", "static_volume", "static_walk", "unit_directions"]
