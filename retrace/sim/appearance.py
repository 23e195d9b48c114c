"""Appearance change between runs (docs/ssmr-model-and-sim.md §9.5): lighting, noise, passers-by.

An :class:`Appearance` is one run's conditions, drawn from its seed: global gain and gamma,
per-surface brightness drift, sensor noise level and a few people walking back and forth.
:meth:`Appearance.frame` gives the :class:`FrameAppearance` of one frame — fresh sensor noise
and a ±1 row vertical jitter every frame (never a fixed pattern, §9.6) — as a pure function of
(seed, frame index, time), so a run renders bit-identically for a seed. ``Appearance.none()``
(teach runs) changes nothing.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np


@dataclasses.dataclass(frozen=True)
class FrameAppearance:
    """Everything the renderer needs to change one frame's appearance."""

    gain: float = 1.0
    gamma: float = 1.0
    surface_gain: np.ndarray | None = None     # (T,) multiplier per texture of the world
    noise_std_grey: float = 0.0                # sensor noise σ in grey levels (0–255)
    noise_seed: int = 0                        # seeds this frame's noise draw
    row_shift: int = 0                         # vertical jitter in output rows (+ = image moves down)
    occluders: tuple[tuple[float, float, float, float], ...] = ()  # (x, y, radius, height) m


@dataclasses.dataclass(frozen=True)
class Person:
    """A person-sized cylinder walking back and forth between two points at a constant speed."""

    a: tuple[float, float]
    b: tuple[float, float]
    speed_mps: float
    phase_s: float
    radius_m: float = 0.25
    height_m: float = 1.75

    def position(self, time_s: float) -> tuple[float, float]:
        """Where the person is at ``time_s`` (a triangle wave along a→b)."""
        length = math.hypot(self.b[0] - self.a[0], self.b[1] - self.a[1])
        if length == 0:
            return self.a
        period = 2 * length / self.speed_mps
        f = ((time_s + self.phase_s) % period) / period
        w = 2 * f if f < 0.5 else 2 - 2 * f
        return self.a[0] + w * (self.b[0] - self.a[0]), self.a[1] + w * (self.b[1] - self.a[1])


@dataclasses.dataclass(frozen=True)
class Appearance:
    """One run's conditions; ``frame(i, t)`` adds the per-frame parts."""

    seed: int = 0
    gain: float = 1.0
    gamma: float = 1.0
    surface_gain: np.ndarray | None = None
    noise_std_grey: float = 0.0
    jitter: bool = False
    people: tuple[Person, ...] = ()

    @classmethod
    def none(cls) -> Appearance:
        """No change at all (teach images, renderer identity checks)."""
        return cls()

    @classmethod
    def random(
        cls, seed: int, texture_count: int, bounds_m: tuple[float, float, float, float],
        *, people: int = 3, surface_std: float = 0.08, noise_std_grey: float = 3.0,
        lighting: bool = True, jitter: bool = True,
    ) -> Appearance:
        """A run's appearance drawn from ``seed`` (§9.5 ranges: gain U(0.7, 1.3), gamma U(0.8, 1.25))."""
        rng = np.random.default_rng(np.random.SeedSequence([seed, 0xA99E]))
        gain = float(rng.uniform(0.7, 1.3)) if lighting else 1.0
        gamma = float(rng.uniform(0.8, 1.25)) if lighting else 1.0
        surface = np.clip(1.0 + surface_std * rng.standard_normal(texture_count), 0.5, 1.5).astype(np.float32)
        x0, y0, x1, y1 = bounds_m
        walkers = tuple(
            Person((float(rng.uniform(x0 + 1, x1 - 1)), float(rng.uniform(y0 + 1, y1 - 1))),
                   (float(rng.uniform(x0 + 1, x1 - 1)), float(rng.uniform(y0 + 1, y1 - 1))),
                   float(rng.uniform(0.6, 1.4)), float(rng.uniform(0, 100)))
            for _ in range(people)
        )
        return cls(seed, gain, gamma, surface, noise_std_grey, jitter, walkers)

    def frame(self, index: int, time_s: float) -> FrameAppearance:
        """The appearance of frame ``index`` taken at ``time_s`` (fresh noise and jitter)."""
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, 0xF4A3E, index]))
        shift = int(rng.integers(-1, 2)) if self.jitter else 0
        occluders = tuple((*p.position(time_s), p.radius_m, p.height_m) for p in self.people)
        return FrameAppearance(self.gain, self.gamma, self.surface_gain, self.noise_std_grey,
                               int(rng.integers(0, 2**31)), shift, occluders)
