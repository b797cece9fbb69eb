"""Settings of the evolutionary process (Chapter 3), validated on creation."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from pcaimit.errors import InvalidValueError

__all__ = ["EvolutionConfig"]


@dataclass(frozen=True)
class EvolutionConfig:
    """Parameters of Sections 3.2-3.4 (defaults as METHOD.md settles them).

    Attributes:
        radius: parents of a condition set are the primitives whose target lies within
            this distance of it, [m] (10 cm in the thesis).
        min_parents: a condition set with fewer parents waits for a later generation (3).
        n_components: principal components of the parents in Eq. 3.2 (4).
        lam: ridge parameter of the initial coefficients (Eq. 2.10), dimensionless.
        sigma_position: half-widths of the bounds of Eq. 3.6 on the coefficients of
            components 1..4 of the ``x, y, z`` rows, [m] (wide on the first two, narrow on
            the rest, as the thesis advises).
        sigma_angle: the same for the ``q_E`` row, [rad].
        max_generations: generation cap of the termination rule.
        max_iterations: optimiser iterations per offspring (L-BFGS-B).
        max_line_search: line-search steps per iteration (L-BFGS-B ``maxls``). Trial points
            outside the reach or joint limits are frequent; with scipy's default of 20 an
            offspring took ~70 evaluations for a 12 % cost reduction, with 4 it takes ~13
            for 9 % (measured on the shelf case's first generation).
        stop_when_worse: stop when the average torque cost rises (Section 3.2.5).
        component_cutoff: the parents' principal components are projected onto the cosine
            functions below this frequency in [Hz] before Eq. 3.2
            (:mod:`pcaimit.evolution.component_smoothing`), ``None`` to use them as they
            are. Beyond the thesis; see that module for the measurement.
    """

    radius: float = 0.10
    min_parents: int = 3
    n_components: int = 4
    lam: float = 1e-2
    sigma_position: tuple[float, float, float, float] = (0.05, 0.05, 0.01, 0.01)
    sigma_angle: tuple[float, float, float, float] = (0.3, 0.3, 0.05, 0.05)
    max_generations: int = 12
    max_iterations: int = 15
    max_line_search: int = 4
    stop_when_worse: bool = True
    component_cutoff: float | None = None

    def __post_init__(self) -> None:
        if not self.radius > 0:
            raise InvalidValueError(f"radius: expected > 0 m, got {self.radius!r}")
        if self.min_parents < 2:
            raise InvalidValueError(f"min_parents: expected >= 2, got {self.min_parents!r}")
        if self.n_components < 1:
            raise InvalidValueError(f"n_components: expected >= 1, got {self.n_components!r}")
        if not self.lam > 0:
            raise InvalidValueError(f"lam: expected > 0, got {self.lam!r}")
        for name in ("sigma_position", "sigma_angle"):
            value = getattr(self, name)
            if len(value) != self.n_components or any(not s >= 0 for s in value):
                raise InvalidValueError(
                    f"{name}: expected {self.n_components} numbers >= 0, got {value!r}"
                )
        if self.max_generations < 1 or self.max_iterations < 1 or self.max_line_search < 1:
            raise InvalidValueError(
                "max_generations, max_iterations, max_line_search: expected >= 1, got "
                f"{self.max_generations!r}, {self.max_iterations!r}, {self.max_line_search!r}"
            )

        if self.component_cutoff is not None and not self.component_cutoff > 0:
            raise InvalidValueError(
                f"component_cutoff: expected None or > 0 Hz, got {self.component_cutoff!r}"
            )

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (for manifests and experiment tracking)."""
        return asdict(self)
