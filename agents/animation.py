"""Episode animations: several rollouts overlaid in one frame, one panel per method, saved as a GIF.

Each panel shows the goal pose (green outline), the object of every rollout (translucent, one
colour per rollout) and the fingers (red disks of the real radius), with the elapsed time. Rollouts
that end early keep their last state. Frames are drawn with Pillow directly (a few milliseconds
each), so a demo animation of a few hundred frames takes seconds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw
from tqdm import tqdm

from certifier.geometry import Shape
from certifier.geometry.transforms import placed_parts

#: One colour per overlaid rollout (tab10, RGB).
ROLLOUT_COLORS = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (148, 103, 189), (140, 86, 75),
                  (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207), (214, 39, 40))


@dataclass(frozen=True)
class AnimationStyle:
    """Sizes of an animation: panel side (px), frame rate, stride over control steps, hold at the end."""

    panel_pixels: int = 280
    fps: float = 10.0
    #: Draw every ``stride``-th control step.
    stride: int = 1
    #: Extra frames holding the final state.
    hold_frames: int = 10
    #: Opacity (0-255) of an object's fill.
    object_alpha: int = 70
    title_pixels: int = 18


def _padded(arrays: Sequence[np.ndarray], length: int) -> np.ndarray:
    """Stack per-rollout sequences, repeating each one's last entry up to ``length``."""
    return np.stack([np.concatenate([a, np.repeat(a[-1:], length - len(a), axis=0)]) for a in arrays])


def frame_indices(length: int, style: AnimationStyle) -> list[int]:
    """Control steps shown by the frames: every ``stride``-th, the last one, then held."""
    frames = list(range(0, length, max(1, style.stride)))
    if frames[-1] != length - 1:
        frames.append(length - 1)
    return frames + [length - 1] * style.hold_frames


class _Panel:
    """World-to-pixel mapping and drawing of one panel."""

    def __init__(self, shape: Shape, half_width: float, style: AnimationStyle) -> None:
        self.shape, self.w, self.style = shape, half_width, style
        self.size = style.panel_pixels
        self.k = self.size / (2.0 * half_width)

    def px(self, pts: np.ndarray) -> list[tuple[float, float]]:
        top = self.style.title_pixels
        return [((x + self.w) * self.k, top + (self.w - y) * self.k) for x, y in np.asarray(pts)]

    def draw(self, title: str, label: str, goal: Sequence[float], poses: np.ndarray, fingers: np.ndarray,
             finger_radius: float) -> Image.Image:
        st = self.style
        img = Image.new("RGBA", (self.size, self.size + st.title_pixels), (250, 249, 246, 255))
        base = ImageDraw.Draw(img)
        base.text((4, 3), title, fill=(0, 0, 0, 255))
        for part in placed_parts(self.shape, goal):
            base.polygon(self.px(part), outline=(49, 163, 84, 255), width=2)
        layer = Image.new("RGBA", img.size, (0, 0, 0, 0))
        over = ImageDraw.Draw(layer)
        for k, pose in enumerate(poses):
            c = ROLLOUT_COLORS[k % len(ROLLOUT_COLORS)]
            for part in placed_parts(self.shape, pose):
                over.polygon(self.px(part), fill=(*c, st.object_alpha), outline=(*c, 220))
        img = Image.alpha_composite(img, layer)
        draw = ImageDraw.Draw(img)
        r = max(finger_radius * self.k, 2.0)
        for p in np.unique(np.round(fingers.reshape(-1, 2), 5), axis=0):
            (x, y), = self.px(p[None, :])
            draw.ellipse((x - r, y - r, x + r, y + r), fill=(203, 24, 29, 170), outline=(0, 0, 0, 255))
        draw.text((4, self.size + st.title_pixels - 14), label, fill=(60, 60, 60, 255))
        return img


def animate_rollouts(shape: Shape, panels: Sequence[tuple[str, Sequence]], path: str | Path,
                     finger_radius: float = 0.0, goal: Sequence[float] = (0.0, 0.0, 0.0),
                     view_half_width: float | None = None, control_dt: float = 0.1,
                     style: AnimationStyle = AnimationStyle(), progress: bool = False) -> Path:
    """Write a GIF of ``panels`` = [(title, rollouts), ...] side by side and return its path.

    Each rollout needs ``object_poses`` (S+1, 3) and ``fingers`` (S+1, N, 2); ``control_dt`` (s)
    labels the frames with time; the view is a square of ``view_half_width`` (m) around the goal
    (default: everything that moves, plus 10 %); ``progress`` shows a bar over the frames.
    """
    if not panels or any(len(r) == 0 for _, r in panels):
        raise ValueError("animate_rollouts needs at least one panel and one rollout per panel")
    length = max(len(r.object_poses) for _, rs in panels for r in rs)
    data = [(title, _padded([r.object_poses for r in rs], length), _padded([r.fingers for r in rs], length))
            for title, rs in panels]
    if view_half_width is None:
        reach = max(float(np.abs(f).max()) + finger_radius for _, _, f in data)
        travel = max(float(np.abs(p[:, :, :2]).max()) + shape.circumradius for _, p, _ in data)
        view_half_width = 1.1 * max(reach, travel)
    panel = _Panel(shape, view_half_width, style)
    images = []
    for s in tqdm(frame_indices(length, style), desc="animation", unit="frame", disable=not progress,
                  leave=False):
        tiles = [panel.draw(title, f"step {s}   t = {s * control_dt:.1f} s", goal, poses[:, s], fingers[:, s],
                            finger_radius) for title, poses, fingers in data]
        width = sum(t.width for t in tiles) + 4 * (len(tiles) - 1)
        frame = Image.new("RGB", (width, tiles[0].height), "white")
        x = 0
        for t in tiles:
            frame.paste(t.convert("RGB"), (x, 0))
            x += t.width + 4
        images.append(frame.quantize(colors=64, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE))
    path = Path(path)
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(round(1000 / style.fps)),
                   loop=0, optimize=True, disposal=1)
    return path
