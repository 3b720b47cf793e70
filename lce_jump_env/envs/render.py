"""Frames of the jumping balloon drawn with numpy alone (no pygame, no matplotlib).

:func:`draw_frame` paints one ``(height, width, 3)`` uint8 frame: the lamp and its light from
above (brighter with the intensity), the elastic substrate (indented where the balloon presses
into it), and the balloon at height ``y`` with radius ``r``: grey when the coating is shut,
glowing orange where the LCE shows through the open coating (``r > R_p``), with the painting
radius drawn as a ring. A gauge at the top left shows the intensity within its band.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .. import physics as ph

__all__ = ["draw_frame", "VIEW"]

#: World window drawn: x in [-VIEW[0], VIEW[0]], height y in [VIEW[1], VIEW[2]].
VIEW = (3.0, -0.8, 12.0)

_SKY = np.array([232, 238, 246], dtype=np.float32)
_LIGHT = np.array([255, 236, 140], dtype=np.float32)
_GROUND = np.array([150, 118, 86], dtype=np.float32)
_GROUND_TOP = np.array([105, 80, 58], dtype=np.float32)
_COATING = np.array([120, 128, 140], dtype=np.float32)
_LCE = np.array([246, 140, 40], dtype=np.float32)
_RING = np.array([60, 64, 72], dtype=np.float32)
_LAMP = np.array([70, 70, 70], dtype=np.float32)


@lru_cache(maxsize=8)
def _grid(width: int, height: int) -> tuple[np.ndarray, np.ndarray, float]:
    """World coordinates of the pixel centres, and the pixels per world unit."""
    xs, y0, y1 = VIEW
    scale = min(width / (2 * xs), height / (y1 - y0))
    X = (np.arange(width) + 0.5 - width / 2) / scale
    Y = y0 + (height - np.arange(height) - 0.5) / scale
    return X[None, :], Y[:, None], scale


def draw_frame(state: np.ndarray, params: np.ndarray, lit: bool, *, width: int = 256,
               height: int = 256, t: float | None = None,
               intensity_range: tuple[float, float] | None = None) -> np.ndarray:
    """One RGB frame of the balloon.

    Parameters
    ----------
    state : the physical state ``(y, ydot, r, rdot, phi)``.
    params : the parameter array (``BalloonParams.as_array()``): ``R_p`` and ``I`` are drawn.
    lit : whether the coating is open.
    width, height : frame size in pixels.
    t : simulated time, drawn as a progress tick along the bottom (modulo 100 units).
    intensity_range : band of the intensity for the gauge (default ``[0, 1]``).

    Returns
    -------
    numpy.ndarray
        ``(height, width, 3)`` uint8.
    """
    if width < 16 or height < 16:
        raise ValueError(f"frames must be at least 16 x 16 pixels, got {width} x {height}")
    X, Y, scale = _grid(int(width), int(height))
    y, r = float(state[0]), float(state[2])
    R_p, I = float(params[ph.R_P_]), float(params[ph.I_])
    img = np.empty((height, width, 3), dtype=np.float32)
    img[:] = _SKY
    # light from the lamp: a soft vertical beam, brighter with the intensity
    beam = np.clip(1.2 - np.abs(X) / VIEW[0], 0.0, 1.0) * min(1.0, 0.35 + 0.9 * I)
    alpha = (0.55 * beam)[..., None] * np.ones_like(Y)[..., None]
    img = img * (1 - alpha) + _LIGHT * alpha
    lamp = (Y > VIEW[2] - 0.35) & (np.abs(X) < 0.6)
    img[lamp] = _LAMP
    # substrate
    ground = Y <= 0.0
    img[ground[:, 0]] = _GROUND
    img[(np.abs(Y) < 1.0 / scale)[:, 0]] = _GROUND_TOP
    # balloon
    d2 = X * X + (Y - y) ** 2
    body = d2 <= r * r
    img[body] = _LCE if lit else _COATING
    ring = np.abs(np.sqrt(d2) - R_p) < 0.9 / scale
    img[ring] = _RING
    # intensity gauge (top left) and time tick (bottom)
    lo, hi = intensity_range if intensity_range is not None else (0.0, 1.0)
    frac = 0.5 if hi <= lo else float(np.clip((I - lo) / (hi - lo), 0.0, 1.0))
    gh, gw = max(3, height // 40), max(10, width // 4)
    img[4:4 + gh, 4:4 + gw] = _RING
    img[5:3 + gh, 5:5 + max(1, int(frac * (gw - 2)))] = _LIGHT
    if t is not None:
        xt = int((float(t) % 100.0) / 100.0 * (width - 1))
        img[height - max(2, height // 64):, max(0, xt - 1):xt + 1] = _RING
    return np.clip(img, 0, 255).astype(np.uint8)
