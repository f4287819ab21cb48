"""Offscreen pygame drawing of the scene to an ``(H, W, 3)`` uint8 array (no display, no ``pygame.init``).

The frame shows exactly the workspace square, y up: the table, the optional initial set (its
translation region shaded, with outlines of the object at the extreme orientations), the goal pose
as a green ghost (filled below the object, outlined above it), the object (one filled polygon per
convex part, a dot at its centroid and a tick
along its body x axis) and the fingers as red disks (at least 2 px wide).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from certifier.geometry import Shape
from certifier.geometry.transforms import transform_points
from certifier.pose_set import PoseBox, PoseSet

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")


@dataclass(frozen=True)
class Palette:
    """Colours (RGB) of the drawing."""

    table: tuple[int, int, int] = (245, 243, 238)
    border: tuple[int, int, int] = (150, 150, 150)
    initial_set: tuple[int, int, int] = (214, 226, 245)
    initial_outline: tuple[int, int, int] = (140, 165, 210)
    goal_fill: tuple[int, int, int] = (205, 238, 205)
    goal_outline: tuple[int, int, int] = (80, 170, 80)
    object_fill: tuple[int, int, int] = (70, 110, 170)
    object_outline: tuple[int, int, int] = (30, 50, 90)
    finger: tuple[int, int, int] = (200, 40, 40)
    marker: tuple[int, int, int] = (255, 255, 255)


PALETTE = Palette()


def _pygame():
    try:
        import pygame
    except ImportError as exc:  # pragma: no cover - pygame is installed with the render extra
        from gymnasium.error import DependencyNotInstalled

        raise DependencyNotInstalled('rendering needs pygame: pip install "certgrasp[render]"') from exc
    return pygame


def _placed(part: np.ndarray, pose: np.ndarray) -> np.ndarray:
    return transform_points(part, pose)


class Renderer:
    """Draws frames of one shape in one workspace; keeps one pygame Surface per frame size."""

    def __init__(self, shape: Shape, workspace_half_width: float, finger_radius: float,
                 goal_pose: tuple[float, float, float], palette: Palette = PALETTE) -> None:
        """Set up the world-to-pixel mapping parameters."""
        self._shape = shape
        self._w = workspace_half_width
        self._r = finger_radius
        self._goal = np.asarray(goal_pose, dtype=float)
        self._palette = palette
        self._surfaces: dict[int, object] = {}

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_surfaces"] = {}  # pygame surfaces do not pickle
        return state

    def _to_px(self, pts: np.ndarray, size: int) -> list[tuple[float, float]]:
        k = size / (2.0 * self._w)
        return [((x + self._w) * k, (self._w - y) * k) for x, y in pts]

    def frame(self, size: int, object_pose: np.ndarray, fingers: np.ndarray,
              initial_set: PoseSet | None = None) -> np.ndarray:
        """A fresh ``(size, size, 3)`` uint8 image of the scene."""
        pygame = _pygame()
        surf = self._surfaces.get(size)
        if surf is None:
            surf = self._surfaces[size] = pygame.Surface((size, size))
        pal = self._palette
        surf.fill(pal.table)
        width = max(1, size // 256)
        if initial_set is not None:
            self._draw_initial_set(surf, size, initial_set, width)
        goal = [self._to_px(_placed(part, self._goal), size) for part in self._shape.parts]
        for pts in goal:
            pygame.draw.polygon(surf, pal.goal_fill, pts)
        pose = np.asarray(object_pose, dtype=float)
        for part in self._shape.parts:
            pts = self._to_px(_placed(part, pose), size)
            pygame.draw.polygon(surf, pal.object_fill, pts)
            pygame.draw.polygon(surf, pal.object_outline, pts, width)
        for pts in goal:  # the ghost's outline stays visible over the object
            pygame.draw.polygon(surf, pal.goal_outline, pts, width)
        centre = self._to_px(pose[None, :2], size)[0]
        tick = self._to_px(_placed(np.array([[0.3 * self._shape.circumradius, 0.0]]), pose), size)[0]
        pygame.draw.line(surf, pal.marker, centre, tick, width)
        pygame.draw.circle(surf, pal.marker, centre, max(1.0, 2 * width))
        rad = max(1.0, self._r * size / (2.0 * self._w))
        for p in self._to_px(np.asarray(fingers, dtype=float), size):
            pygame.draw.circle(surf, pal.finger, p, rad)
        pygame.draw.rect(surf, pal.border, pygame.Rect(0, 0, size, size), width)
        # tobytes is row-major RGB already (faster than surfarray + transpose); copy -> writable
        return np.frombuffer(pygame.image.tobytes(surf, "RGB"), np.uint8).reshape(size, size, 3).copy()

    def _draw_initial_set(self, surf: object, size: int, pose_set: PoseSet, width: int) -> None:
        pygame = _pygame()
        pal = self._palette
        if isinstance(pose_set, PoseBox):
            cx, cy, ct = pose_set.center
            hx, hy, ht = pose_set.half_widths
            regions = [np.array([[cx - hx, cy - hy], [cx + hx, cy - hy], [cx + hx, cy + hy],
                                 [cx - hx, cy + hy]])]
            centre, thetas = np.array([cx, cy]), (ct - ht, ct + ht)
        else:
            regions = [np.asarray(s.polygon.exterior.coords)[:-1] for s in pose_set.slices]
            centre = np.mean([np.asarray(s.polygon.centroid.coords[0]) for s in pose_set.slices], axis=0)
            thetas = pose_set.theta_range
        for theta in thetas:
            for part in self._shape.parts:
                pts = self._to_px(_placed(part, np.array([centre[0], centre[1], theta])), size)
                pygame.draw.polygon(surf, pal.initial_outline, pts, width)
        for region in regions:
            pts = self._to_px(region, size)
            if len(pts) >= 3:
                pygame.draw.polygon(surf, pal.initial_set, pts)
                pygame.draw.polygon(surf, pal.initial_outline, pts, width)
