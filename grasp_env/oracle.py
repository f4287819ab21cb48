"""The certifier as a reward oracle (``reward_mode="certificate"`` / ``"tracking"``) and as an episode judge.

:class:`CertifierOracle` implements :class:`grasp_env.rewards.RewardOracle`.

``"certificate"`` — per step, from the true object pose and the current fingers:

* ``caged`` (0/1), conservative: 1 only with a proof. Fast path: while a certificate is in force
  (the episode started in its certified initial set and the fingers have stayed within
  ``track_tol`` of its reference trajectory, :mod:`grasp_env.reference`), the certificate's
  verified invariance proves the cage. Otherwise the check of :mod:`grasp_env.cage_check` must
  prove it: rotation-invariant shortcuts first (a free ray rejects, a cycle of fingers closer than
  the shape's chord width proves), then over-approximate slices around the current orientation.
* ``contraction`` in [0, 1]: ``1 - a_t / a_ref`` while caged, where ``a_t`` is the area of the
  over-approximate free region holding the object in its orientation slice and ``a_ref`` the
  first such area of a caged step in the episode; 0 when not caged. While the certificate is in
  force the slice is that of the reference fingers (within ``track_tol`` of the real ones), cached
  per (step, orientation slice) for all episodes of the certificate.
* ``goal_grasp`` (0/1): the object is within the success tolerance of the goal, the fingers in
  contact form a first-order form-closure grasp, and that grasp is observable (the certificate's
  verified goal waypoints, or the independent verifier's consistent-pose search otherwise).

``reward = w_caged * caged + w_contraction * contraction + goal_bonus * goal_grasp``.

``"tracking"`` — ``reward = -mean_n |p_n - ref_n(k)| / workspace_half_width`` with ``ref(k)`` the
certified reference after the same number k of control steps (held at the goal afterwards); needs
a certificate.

:class:`CertifyEpisode` (a wrapper) records the fingers and, at the end of every episode, asks the
independent verifier whether the recorded trajectory itself certifies the grasp
(:func:`certifier.trajectory.certify_trajectory`): ``info["certified"]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from certifier.geometry import Shape
from certifier.geometry.facets import facets
from certifier.geometry.immobilize import SPAN_TOL, is_form_closure, wrench_matrix
from certifier.geometry.primitives import unrotate
from certifier.geometry.shape import shape_digest
from certifier.geometry.symmetry import symmetry_group
from grasp_env.cage_check import BandCage, BandCageConfig
from grasp_env.config import EnvConfig
from grasp_env.reference import DEFAULT_SPEED_FRACTION, TimedPlan, timed_plan
from grasp_env.rewards import OracleUnavailableError, pose_error

TERM_KEYS_CERTIFICATE = ("caged", "contraction", "free_area_mm2", "goal_grasp", "certificate_path")
TERM_KEYS_TRACKING = ("tracking_error",)
#: Observability verdicts of finger placements off the certificate are cached on this grid (m): a
#: placement within half a cell of a searched one reuses its verdict (the search costs seconds).
OBSERVABLE_CACHE_GRID = 1e-4
#: Four-contact form-closure tests whose singular value or margin lies within this of the LP's
#: tolerance are left to the LP (:func:`form_closure`).
FORM_CLOSURE_TIE = 1e-6


def form_closure(points: np.ndarray, normals: np.ndarray) -> bool:
    """:func:`certifier.geometry.immobilize.is_form_closure`, without its LP unless a case is a near-tie.

    Four wrenches of rank 3 balance only along the null vector ``v`` of the wrench matrix, so the
    LP's margin (max t with ``t <= lam <= 1``, ``W lam = 0``) is ``min(v) / max(v)`` when ``v`` has
    one strict sign and 0 otherwise (then ``min(v) / max(v) < 0``: no closure, decided without the LP
    unless the ratio is a near-tie). Five or more go to :func:`_spans_decisively`. Ratios within
    :data:`FORM_CLOSURE_TIE` of the tolerance, and fewer than four contacts, go to the LP.
    """
    points = np.asarray(points, dtype=float)
    if len(points) > 4:
        W = wrench_matrix(points, normals)
        W[2] /= max(float(np.abs(points).max()), 1e-12)
        got = _spans_decisively(W)
        return is_form_closure(points, normals) if got is None else got
    if len(points) != 4:
        return is_form_closure(points, normals)
    W = wrench_matrix(points, normals)
    W[2] /= max(float(np.abs(points).max()), 1e-12)
    _, sv, vt = np.linalg.svd(W)
    if abs(sv[-1] - SPAN_TOL) <= FORM_CLOSURE_TIE:
        return is_form_closure(points, normals)
    if sv[-1] <= SPAN_TOL:
        return False
    v = vt[-1] if vt[-1].sum() > 0 else -vt[-1]
    ratio = float(v.min() / v.max())  # the margin when positive; mixed signs (< 0): margin 0
    if abs(ratio - SPAN_TOL) <= FORM_CLOSURE_TIE:
        return is_form_closure(points, normals)
    return ratio > SPAN_TOL


def _spans_decisively(W: np.ndarray) -> bool | None:
    """Whether the columns of ``W`` (3 x k) positively span R³, or None for a near-tie.

    Rank-3 columns fail to span positively iff a closed half-space ``c . x <= 0`` holds them all, and
    such a ``c`` can be taken orthogonal to two of them (:func:`certifier.geometry.immobilize.
    positively_spans_r3`); positive spanning is what the LP of ``is_form_closure`` decides (rank 3 and
    a strictly positive balance). Decisive only when the smallest singular value of the normalised
    columns and every product with a candidate ``c`` (the two columns defining it excluded) are
    farther than :data:`FORM_CLOSURE_TIE` from 0.
    """
    U = W / np.linalg.norm(W, axis=0)
    if np.linalg.svd(U, compute_uv=False)[-1] <= FORM_CLOSURE_TIE:
        return None
    k = U.shape[1]
    ii, jj = np.triu_indices(k, 1)
    c = np.cross(U[:, ii].T, U[:, jj].T)
    norms = np.linalg.norm(c, axis=1)
    if np.any(norms <= FORM_CLOSURE_TIE):
        return None  # two (nearly) parallel columns: leave it to the LP
    dots = (c / norms[:, None]) @ U
    dots[np.arange(len(ii)), ii] = np.nan  # the defining columns are orthogonal to c
    dots[np.arange(len(jj)), jj] = np.nan
    if np.any(np.abs(dots[~np.isnan(dots)]) <= FORM_CLOSURE_TIE):
        return None
    hi, lo = np.nanmax(dots, axis=1), np.nanmin(dots, axis=1)
    return bool(np.all(hi > 0) and np.all(lo < 0))


@dataclass(frozen=True)
class OracleConfig:
    """Weights and tolerances of :class:`CertifierOracle`."""

    w_caged: float = 0.5
    w_contraction: float = 0.5
    goal_bonus: float = 10.0
    #: Fingers within this (m) of the certified reference keep the certificate in force; below the
    #: verifier's absolute margin (1e-7 m), which absorbs such deviations.
    track_tol: float = 5e-8
    #: A finger counts as touching a facet when its gap is within this (m).
    contact_tol: float = 3e-4
    #: Contacts closer than this fraction of a facet's length to its ends are not counted (corner
    #: contacts have no well-defined normal).
    facet_end_margin: float = 0.02
    band: BandCageConfig = field(default_factory=BandCageConfig)
    speed_fraction: float = DEFAULT_SPEED_FRACTION


class CertifierOracle:
    """Per-step certifier signals for one environment (see the module docstring)."""

    def __init__(self, options: OracleConfig = OracleConfig()) -> None:
        """Options only; the shape and configuration arrive with :meth:`reset`."""
        self.options = options
        self._shape: Shape | None = None
        self._band: BandCage | None = None
        self._band_key: tuple | None = None
        self._config: EnvConfig | None = None
        self._cert: Any = None
        self._plan: TimedPlan | None = None
        self._in_force = False
        self._a_ref: float | None = None
        self._observable_cache: dict[bytes, bool] = {}
        self._facet_arrays: tuple = ()
        self._ref_holes: dict[tuple[int, int], Any] = {}
        self._inv_edge2 = np.zeros(0)
        self._symmetry: Any = None

    # ------------------------------------------------------------------------------------------
    def reset(self, certificate: Any, shape: Any, config: EnvConfig) -> None:
        """Start an episode; ``"tracking"`` needs a certificate."""
        if config.reward_mode == "tracking" and certificate is None:
            raise OracleUnavailableError(
                "reward_mode='tracking' needs a certificate (the certified trajectory "
                "to track is not available); pass certificate=... or "
                "reset(options={'certificate': ...})"
            )
        key = (shape_digest(shape), config.finger_radius, self.options.band)
        if self._band_key != key:
            self._band = BandCage(shape, config.finger_radius, self.options.band)
            self._band_key = key
            self._observable_cache = {}
            fs = facets(shape)
            edges = [f for f in fs if not f.is_vertex_point]
            vps = [f for f in fs if f.is_vertex_point]
            self._facet_arrays = (
                np.array([f.start for f in edges]),
                np.array([f.end - f.start for f in edges]),
                np.array([f.normal for f in edges]),
                np.array([f.start for f in vps]).reshape(-1, 2),
                [np.array(f.normals) for f in vps],
            )
            edge_vec = self._facet_arrays[1]
            self._inv_edge2 = 1.0 / np.einsum("fk,fk->f", edge_vec, edge_vec)
            self._symmetry = symmetry_group(shape)
        if certificate is not self._cert:
            self._ref_holes = {}
        self._shape, self._config, self._cert = shape, config, certificate
        self._plan = (
            None
            if certificate is None
            else timed_plan(
                np.asarray(certificate.waypoints, dtype=float),
                config.max_step_travel,
                self.options.speed_fraction,
            )
        )
        self._in_force = False
        self._a_ref = None

    def reward(
        self, object_pose: np.ndarray, fingers: np.ndarray, step: int
    ) -> tuple[float, dict[str, float]]:
        """Reward and terms after ``step`` control steps (``step == 0`` at reset)."""
        if self._config is None:
            raise RuntimeError("CertifierOracle.reward called before reset")
        if self._config.reward_mode == "tracking":
            err = self.tracking_error(fingers, step)
            return -err / self._config.workspace_half_width, {"tracking_error": err}
        return self.certificate_reward(object_pose, fingers, step)

    # ------------------------------------------------------------------------------------------
    def tracking_error(self, fingers: np.ndarray, step: int) -> float:
        """Mean distance (m) of the fingers to the certified reference after ``step`` control steps."""
        if self._plan is None:
            raise OracleUnavailableError("no certificate: the tracking error is undefined")
        ref = self._plan.position(step)
        return float(np.linalg.norm(np.asarray(fingers, dtype=float) - ref, axis=1).mean())

    def caged(self, object_pose: np.ndarray, fingers: np.ndarray, step: int) -> tuple[bool, float, bool]:
        """(proven caged, free area m², proven by the certificate) for the current state."""
        pose = np.asarray(object_pose, dtype=float)
        fingers = np.asarray(fingers, dtype=float)
        if self._plan is not None:
            if step == 0:
                init = getattr(self._cert, "initial_set", None)
                self._in_force = bool(init is not None and init.contains(pose))
            if self._in_force and np.abs(fingers - self._plan.position(step)).max() > self.options.track_tol:
                self._in_force = False  # the certificate covers its own finger trajectory only
        if self._in_force:
            # The fingers are on the reference (within track_tol): the holes of the reference fingers
            # at this step and slice serve every episode of the certificate.
            k = min(step, self._plan.n_steps)
            key = (k, self._band._interval(float(pose[2])))
            holes = self._ref_holes.get(key)
            if holes is None:
                holes = self._ref_holes[key] = self._band.slice_holes(self._plan.position(k), float(pose[2]))
            return True, self._band.slice_area(pose, fingers, holes), True
        signal = self._band.check(pose, fingers)
        return signal.caged, signal.area, False

    def certificate_reward(
        self, object_pose: np.ndarray, fingers: np.ndarray, step: int
    ) -> tuple[float, dict[str, float]]:
        """The ``"certificate"`` reward and its terms."""
        o = self.options
        caged, area, by_cert = self.caged(object_pose, fingers, step)
        contraction = 0.0
        if caged and area > 0:
            if self._a_ref is None:
                self._a_ref = area
            contraction = float(min(max(1.0 - area / self._a_ref, 0.0), 1.0))
        goal = self.goal_grasp(object_pose, fingers)
        reward = o.w_caged * float(caged) + o.w_contraction * contraction + o.goal_bonus * float(goal)
        return float(reward), {
            "caged": float(caged),
            "contraction": contraction,
            "free_area_mm2": area * 1e6,
            "goal_grasp": float(goal),
            "certificate_path": float(by_cert),
        }

    # ------------------------------------------------------------------------------------------
    def contacts(self, object_pose: np.ndarray, fingers: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Body-frame contact points and facet normals of the fingers touching facet interiors.

        A contact needs the finger's gap to the facet within ``contact_tol``, the foot of the
        perpendicular strictly inside the facet (by ``facet_end_margin``) and the finger on the outer
        side. A point finger (radius 0) in a concave corner touches both of its edges.
        """
        r, o = self._config.finger_radius, self.options
        x, y, th = (float(v) for v in object_pose)
        body = unrotate(np.asarray(fingers, dtype=float) - np.array([x, y]), th)
        start, edge, normal, corners, corner_normals = self._facet_arrays
        rel = body[:, None, :] - start[None]
        u = np.einsum("nfk,fk->nf", rel, edge) * self._inv_edge2
        foot = start[None] + np.clip(u, 0.0, 1.0)[..., None] * edge[None]
        off = body[:, None, :] - foot
        gap = np.sqrt(np.einsum("nfk,nfk->nf", off, off)) - r
        ok = (np.abs(gap) <= o.contact_tol) & (u > o.facet_end_margin) & (u < 1 - o.facet_end_margin)
        if not ok.any() and r > 0:
            return np.zeros((0, 2)), np.zeros((0, 2))
        ok &= np.einsum("nfk,fk->nf", off, normal) > 0
        n_idx, f_idx = np.nonzero(ok)
        points, normals = [foot[n_idx, f_idx]], [normal[f_idx]]
        if r == 0 and len(corners):
            near = np.linalg.norm(body[:, None, :] - corners[None], axis=2) <= o.contact_tol
            for k in np.nonzero(near)[1]:
                points.append(np.repeat(corners[k : k + 1], 2, axis=0))
                normals.append(corner_normals[k])
        return np.vstack(points).reshape(-1, 2), np.vstack(normals).reshape(-1, 2)

    def goal_grasp(self, object_pose: np.ndarray, fingers: np.ndarray) -> bool:
        """Within the success tolerance, in first-order form closure, and observable (module docstring)."""
        cfg = self._config
        et, er = pose_error(np.asarray(object_pose, dtype=float), cfg.goal_pose, self._symmetry)
        if et > cfg.success_translation_tol or er > cfg.success_rotation_tol:
            return False
        points, normals = self.contacts(object_pose, fingers)
        if len(points) < 4 or not form_closure(points, normals):
            return False
        return self.observable(np.asarray(fingers, dtype=float))

    def observable(self, fingers: np.ndarray) -> bool:
        """Whether the goal is the only pose (up to symmetry) consistent with these finger contacts."""
        cert = self._cert
        if (
            cert is not None
            and np.abs(fingers - np.asarray(cert.waypoints[-1])).max() <= self.options.contact_tol
            and bool(getattr(cert, "is_certified", False))
        ):
            return True  # the certificate's verified observability of its goal waypoints
        key = np.round(fingers / OBSERVABLE_CACHE_GRID).astype(np.int64).tobytes()
        got = self._observable_cache.get(key)
        if got is None:
            from certifier.verify import VerifierConfig
            from certifier.verify.observe import consistent_pose_search

            res = consistent_pose_search(
                self._shape,
                fingers,
                self._config.finger_radius,
                np.asarray(self._config.goal_pose, dtype=float),
                VerifierConfig(),
            )
            got = res.verdict.value == "CERTIFIED"
            self._observable_cache[key] = got
        return got


class CertifyEpisode(gym.Wrapper):
    """Adds ``info["certified"]`` (bool) and ``info["certification"]`` (str) to every step.

    Both are ``False`` / ``""`` until the last step of an episode (terminated or truncated); there
    the recorded finger trajectory is judged by :func:`certifier.trajectory.certify_trajectory`,
    started at the episode's true initial pose, with the environment's success tolerances as the
    convergence tolerances. Verification takes seconds: use it for evaluation, not for training.
    """

    def __init__(self, env: gym.Env, verifier_config: Any = None) -> None:
        """Wrap ``env`` (a SensorlessGrasp environment, possibly wrapped)."""
        super().__init__(env)
        self.verifier_config = verifier_config
        self._traj: list[np.ndarray] = []
        self._initial: np.ndarray | None = None
        self.last_verdict: Any = None

    def reset(self, **kwargs: Any) -> tuple[Any, dict]:
        """Reset and start recording."""
        obs, info = self.env.reset(**kwargs)
        self._traj = [np.asarray(info["fingers"], dtype=float).copy()]
        self._initial = np.asarray(info["object_pose"], dtype=float).copy()
        self.last_verdict = None
        info["certified"], info["certification"] = False, ""
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        """Step, record, and judge the trajectory at the end of the episode."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._traj.append(np.asarray(info["fingers"], dtype=float).copy())
        info["certified"], info["certification"] = False, ""
        if terminated or truncated:
            from certifier.trajectory import certify_trajectory

            env = self.env.unwrapped
            cfg = env.config
            verdict = certify_trajectory(
                env.shape,
                np.stack(self._traj),
                cfg.finger_radius,
                goal=cfg.goal_pose,
                initial_pose=self._initial,
                config=self.verifier_config,
                tolerances=(cfg.success_translation_tol, cfg.success_rotation_tol),
            )
            self.last_verdict = verdict
            info["certified"], info["certification"] = bool(verdict.certified), verdict.reason
        return obs, reward, terminated, truncated, info
