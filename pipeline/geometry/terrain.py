"""Terrain heightfields: fBm value noise, deterministic per seed, and height queries."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class Heightfield:
    """heights: (n, n) float64 metres on a square of side `size` metres centred on the origin
    (x along columns, z along rows)."""

    heights: np.ndarray
    size: float

    @property
    def resolution(self) -> int:
        return self.heights.shape[0]

    def height_at(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Bilinear height (metres) at world positions x, z (same shape)."""
        n = self.resolution
        u = np.clip((np.asarray(x) / self.size + 0.5) * (n - 1), 0, n - 1 - 1e-9)
        v = np.clip((np.asarray(z) / self.size + 0.5) * (n - 1), 0, n - 1 - 1e-9)
        i, j = np.floor(v).astype(int), np.floor(u).astype(int)
        fv, fu = v - i, u - j
        h = self.heights
        return ((h[i, j] * (1 - fu) + h[i, j + 1] * fu) * (1 - fv)
                + (h[i + 1, j] * (1 - fu) + h[i + 1, j + 1] * fu) * fv)


def fbm_heightfield(rng: np.random.Generator, resolution: int, size: float, height: float,
                    octaves: int = 6) -> Heightfield:
    """Fractal sum of smoothly interpolated value-noise octaves, scaled to `height` metres."""
    total = np.zeros((resolution, resolution))
    amplitude, weight = 1.0, 0.0
    for octave in range(octaves):
        cells = 2 ** (octave + 1) + 1
        lattice = rng.uniform(-1.0, 1.0, (cells, cells))
        t = np.linspace(0.0, cells - 1, resolution)
        i = np.minimum(np.floor(t).astype(int), cells - 2)
        f = t - i
        f = f * f * (3 - 2 * f)  # smoothstep between lattice values
        rows = lattice[i] * (1 - f)[:, None] + lattice[i + 1] * f[:, None]
        total += amplitude * (rows[:, i] * (1 - f)[None, :] + rows[:, i + 1] * f[None, :])
        weight += amplitude
        amplitude *= 0.5
    return Heightfield(heights=total / weight * height, size=float(size))


def poisson_disk(rng: np.random.Generator, count: int, size: float, spacing: float,
                 tries: int = 30) -> np.ndarray:
    """Up to `count` (x, z) points in the square, no two closer than `spacing` (dart throwing)."""
    points: list[np.ndarray] = []
    for _ in range(count * tries):
        if len(points) >= count:
            break
        p = rng.uniform(-0.45 * size, 0.45 * size, 2)
        if not points or np.min(np.linalg.norm(np.array(points) - p, axis=1)) >= spacing:
            points.append(p)
    return np.array(points).reshape(-1, 2)
