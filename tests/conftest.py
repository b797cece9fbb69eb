"""Shared fixtures: seeded generators and smooth synthetic demonstrations."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_FIXTURES = REPO.parent / "shared" / "fixtures" / "mocap"


def reaching_demos(
    rng: np.random.Generator, n_demos: int = 8, n_steps: int = 201, n_dims: int = 4
) -> np.ndarray:
    """Smooth reaching-like motions with independent modes, shape (n_demos, n_steps, n_dims)."""
    s = np.linspace(0.0, 1.0, n_steps)[:, None]
    ramp = 10 * s**3 - 15 * s**4 + 6 * s**5
    out = []
    for _ in range(n_demos):
        start = rng.normal(0.0, 0.05, n_dims)
        goal = rng.normal(0.3, 0.1, n_dims)
        bump = rng.normal(0.0, 0.05, n_dims) * np.sin(np.pi * s)
        wiggle = rng.normal(0.0, 0.02, n_dims) * np.sin(2 * np.pi * s)
        tilt = rng.normal(0.0, 0.02, n_dims) * s**2
        out.append(start + (goal - start) * ramp + bump + wiggle + tilt)
    return np.stack(out)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


@pytest.fixture
def demos(rng: np.random.Generator) -> np.ndarray:
    return reaching_demos(rng)
