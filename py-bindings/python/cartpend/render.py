"""Frames of the rig drawn with numpy alone (no pygame needed for rgb_array).

A frame shows the rail with its hard stops, the +-soft-limit switches (red),
the cart, the pendulum, the reference position (Track, blue tick) and a bar
of the command that reached the motor (green to the right, red to the left,
full width = the amplifier limit). "human" mode shows the same frames in a
matplotlib window (optional dependency).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium.error import DependencyNotInstalled

WIDTH, HEIGHT = 600, 480
PX_PER_M = 250.0
PIVOT_Y = 250

BACKGROUND = (255, 255, 255)
RAIL = (90, 90, 90)
SOFT = (220, 40, 40)
CART = (40, 40, 40)
POLE = (202, 152, 101)
AXLE = (129, 132, 203)
REF = (40, 90, 220)
BAR_POS = (40, 170, 70)
BAR_NEG = (220, 70, 40)


class Renderer:
    """Draws frames for one environment's geometry."""

    def __init__(self, rail_half_length_m: float, soft_limit_m: float, pendulum_length_m: float):
        self.rail = rail_half_length_m
        self.soft = soft_limit_m
        self.length_px = pendulum_length_m * PX_PER_M
        self._background = self._draw_background()
        ys, xs = np.mgrid[0:HEIGHT, 0:WIDTH]
        self._xs = xs.astype(np.float32)
        self._ys = ys.astype(np.float32)
        self._window = None

    @staticmethod
    def to_px(x_m: float) -> float:
        return WIDTH / 2 + x_m * PX_PER_M

    def _draw_background(self) -> np.ndarray:
        img = np.empty((HEIGHT, WIDTH, 3), dtype=np.uint8)
        img[:] = BACKGROUND
        y0 = PIVOT_Y + 14
        left, right = int(self.to_px(-self.rail)), int(self.to_px(self.rail))
        img[y0 : y0 + 3, max(left, 0) : min(right, WIDTH)] = RAIL
        for end in (left, right):
            if 0 <= end < WIDTH:
                img[y0 - 12 : y0 + 10, max(end - 2, 0) : end + 2] = RAIL
        if np.isfinite(self.soft):
            for s in (-self.soft, self.soft):
                px = int(self.to_px(s))
                if 0 <= px < WIDTH:
                    img[y0 - 24 : y0 + 12, max(px - 1, 0) : px + 2] = SOFT
        # command bar frame
        img[18:20, 50 : WIDTH - 50] = RAIL
        img[10:28, WIDTH // 2 - 1 : WIDTH // 2 + 1] = RAIL
        return img

    def frame(self, x_m: float, theta_rad: float, command_fraction: float, x_ref_m: float | None = None) -> np.ndarray:
        img = self._background.copy()
        cx = self.to_px(x_m)
        # cart
        x0, x1 = int(round(cx - 0.065 * PX_PER_M)), int(round(cx + 0.065 * PX_PER_M))
        x0c, x1c = max(x0, 0), min(x1, WIDTH)
        if x1c > x0c:
            img[PIVOT_Y - 10 : PIVOT_Y + 14, x0c:x1c] = CART
        if x_ref_m is not None:
            rx = int(round(self.to_px(x_ref_m)))
            if 0 <= rx < WIDTH:
                img[PIVOT_Y + 18 : PIVOT_Y + 34, max(rx - 1, 0) : rx + 2] = REF
        # pendulum: every pixel within 4 px of the segment pivot -> tip
        tx = cx + self.length_px * np.sin(theta_rad)
        ty = PIVOT_Y - self.length_px * np.cos(theta_rad)
        r = 4.0
        bx0, bx1 = int(max(min(cx, tx) - r, 0)), int(min(max(cx, tx) + r + 1, WIDTH))
        by0, by1 = int(max(min(PIVOT_Y, ty) - r, 0)), int(min(max(PIVOT_Y, ty) + r + 1, HEIGHT))
        if bx1 > bx0 and by1 > by0:
            px = self._xs[by0:by1, bx0:bx1] - cx
            py = self._ys[by0:by1, bx0:bx1] - PIVOT_Y
            dx, dy = tx - cx, ty - PIVOT_Y
            seg2 = dx * dx + dy * dy
            u = np.clip((px * dx + py * dy) / seg2, 0.0, 1.0) if seg2 > 0 else np.zeros_like(px)
            d2 = (px - u * dx) ** 2 + (py - u * dy) ** 2
            img[by0:by1, bx0:bx1][d2 <= r * r] = POLE
            a2 = px * px + py * py
            img[by0:by1, bx0:bx1][a2 <= 9.0] = AXLE
        # command bar
        f = float(np.clip(command_fraction, -1.0, 1.0)) if np.isfinite(command_fraction) else 0.0
        half = WIDTH // 2 - 50
        end = int(round(WIDTH / 2 + f * half))
        if end > WIDTH // 2:
            img[12:26, WIDTH // 2 : end] = BAR_POS
        elif end < WIDTH // 2:
            img[12:26, end : WIDTH // 2] = BAR_NEG
        return img

    def show(self, frame: np.ndarray, fps: float) -> None:
        """Shows a frame in a matplotlib window ("human" mode)."""
        try:
            import matplotlib.pyplot as plt
        except ImportError as e:  # pragma: no cover - optional dependency
            raise DependencyNotInstalled(
                'render_mode="human" needs matplotlib: pip install "cartpend[human]"'
            ) from e
        if self._window is None:
            plt.ion()
            fig, ax = plt.subplots(figsize=(WIDTH / 100, HEIGHT / 100))
            ax.set_axis_off()
            self._window = (fig, ax.imshow(frame))
        fig, im = self._window
        im.set_data(frame)
        fig.canvas.draw_idle()
        plt.pause(1.0 / fps)

    def close(self) -> None:
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window[0])
            self._window = None


class EnvView:
    """An env's drawing: the renderer made on first use from its task spec, a
    frame per call (rgb_array) or shown (human), and the warning gymnasium
    asks for when there is no render mode. Shared by the single, vector and
    rig envs so that they draw alike."""

    def __init__(self, spec, fps: int):
        self._spec = spec
        self._fps = fps
        self._renderer: Renderer | None = None

    def draw(self, render_mode: str | None, x_m: float, theta_rad: float, applied: float, x_ref_m: float | None):
        if render_mode is None:
            gym.logger.warn(
                "render() called without a render_mode; pass render_mode='rgb_array' or 'human' to gymnasium.make"
            )
            return None
        if self._renderer is None:
            s, p = self._spec, self._spec.profile
            self._renderer = Renderer(p.get("rig.rail_half_length_m"), s.x_limit_m, p.get("rig.pendulum_length_m"))
        frame = self._renderer.frame(x_m, theta_rad, applied / self._spec.command_limit, x_ref_m)
        if render_mode == "human":
            self._renderer.show(frame, self._fps)
            return None
        return frame

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
