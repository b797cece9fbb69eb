"""Settings of the evolutionary process (Chapter 3), validated on creation."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Literal

from pcaimit.errors import InvalidValueError

__all__ = ["METHODS", "EvolutionConfig", "Method"]


Method = Literal["pcaimit", "thesis"]
METHODS: tuple[str, ...] = ("pcaimit", "thesis")

#: Defaults that depend on the method: ``(pcaimit, thesis)``.
_DEFAULTS: dict[str, tuple[Any, Any]] = {
    "n_components": (2, 4),
    "max_iterations": (15, 500),
    "max_line_search": (4, 20),
    "component_cutoff": (0.5, None),
    "start_cutoff": (2.0, None),
    "peak_mean_tolerance": (1.05, None),
    "average_never_rises": (True, False),
}

#: Fields whose ``None`` means "off"; their "take the method's default" marker is "default".
_OPTIONAL = ("component_cutoff", "start_cutoff", "peak_mean_tolerance")


@dataclass(frozen=True)
class EvolutionConfig:
    """Parameters of Sections 3.2-3.4 (defaults as METHOD.md and issue 15 settle them).

    Fields left at ``None`` take the default of ``method`` on creation.

    Attributes:
        method: ``"pcaimit"`` (default): the measured fix of issue 15 (2 components, the
            optimiser moves only along their low-pass part, Hermite curve fitting, the
            like-for-like termination test). ``"thesis"``: Eq. 3.2-3.6 as written (4
            components and the offset, the boundary conditions solved exactly so that one
            coefficient per dimension is free, the bounds of Eq. 3.6 on all 5
            coefficients, the optimiser run to convergence, the literal rule of 3.2.5); see
            :mod:`pcaimit.evolution.thesis_offspring`.
        radius: parents of a condition set are the primitives whose target lies within
            this distance of it, [m] (10 cm in the thesis).
        min_parents: a condition set with fewer parents waits for a later generation (3).
        n_components: principal components of the parents in Eq. 3.2 (pcaimit 2, thesis 4).
            With unit-RMS components the ridge start (Eq. 2.10) weighs the 3rd and 4th
            components, which with few parents are mostly the demonstrations' tremor, as
            much as the dominant ones: with 4, the start of generation 3 of the table case
            has 20 speed peaks, with 2 it has 5 (benchmarks/screen_offspring.py).
        lam: ridge parameter of the initial coefficients (Eq. 2.10), dimensionless.
        sigma_position: half-widths of the bounds of Eq. 3.6 on the coefficients of the
            components of the ``x, y, z`` rows, [m], one per component (default 5 cm on
            the first two, 1 cm on the rest, as the thesis advises); in the thesis method
            one more entry for the offset ``gamma_5`` (default 1 cm).
        sigma_angle: the same for the ``q_E`` row, [rad] (0.3, 0.3, then 0.05; offset 0.05).
        max_generations: generation cap of the termination rule.
        max_iterations: optimiser iterations per offspring (L-BFGS-B; pcaimit 15, thesis
            500, i.e. to convergence).
        max_line_search: line-search steps per iteration (L-BFGS-B ``maxls``; pcaimit 4,
            thesis 20). Trial points outside the reach or joint limits are frequent; with
            scipy's default of 20 an offspring took ~70 evaluations for a 12 % cost
            reduction, with 4 it takes ~13 for 9 % (shelf case, first generation).
        stop_when_worse: stop when the average torque cost rises (Section 3.2.5).
        average_never_rises: survivor selection keeps the database's average torque cost
            (Fig. 4.3) from rising: a generation admits the offspring of condition sets
            that were empty cheapest first, as long as the average stays at or below the
            previous generation's; the others are deferred to the next generation, when the
            incumbents' improvements make room (:func:`pcaimit.evolution.select_survivors`).
            A generation that would otherwise accept nothing admits them all: spreading
            over the workspace comes first. pcaimit ``True``, thesis ``False``. Without it
            the shelf case's average rose in generation 8 (58.581 -> 58.588), when three
            far sets were filled at 62.8 on average.
        component_cutoff: the optimiser moves the offspring only along the low-pass part
            of the components (:mod:`pcaimit.reconstruction.lowpass`, gain 1/2 at this
            frequency in [Hz]); ``None`` to use them as they are (pcaimit 0.5 Hz, thesis
            ``None``).
        start_cutoff: the components are low-passed at this frequency [Hz] before
            anything else, so also for the ridge start of Eq. 2.10 (pcaimit 2 Hz, thesis
            ``None``). Without it the starts of later generations inherit the ripples of
            earlier offspring and the shelf case drifts from 1 to 8 speed peaks.
        peak_mean_tolerance: a human-likeness constraint on the optimiser's result: the
            offspring is the cheapest trial point whose peak / mean wrist speed is at most
            this factor times the parents' median (the start counts even above it);
            ``None`` for no constraint (pcaimit 1.05, thesis ``None``). The torque optimum
            speeds the middle of the reach up: table case, 2.18 against the demonstrations'
            1.91 without it.
    """

    method: Method = "pcaimit"
    radius: float = 0.10
    min_parents: int = 3
    n_components: int = None  # type: ignore[assignment]
    lam: float = 1e-2
    sigma_position: tuple[float, ...] = None  # type: ignore[assignment]
    sigma_angle: tuple[float, ...] = None  # type: ignore[assignment]
    max_generations: int = 12
    max_iterations: int = None  # type: ignore[assignment]
    max_line_search: int = None  # type: ignore[assignment]
    stop_when_worse: bool = True
    component_cutoff: float | None = "default"  # type: ignore[assignment]
    start_cutoff: float | None = "default"  # type: ignore[assignment]
    peak_mean_tolerance: float | None = "default"  # type: ignore[assignment]
    average_never_rises: bool = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise InvalidValueError(
                f"method: expected one of {', '.join(METHODS)}, got {self.method!r}"
            )
        pick = METHODS.index(self.method)
        for name, defaults in _DEFAULTS.items():
            value = getattr(self, name)
            if value is None if name not in _OPTIONAL else value == "default":
                object.__setattr__(self, name, defaults[pick])
        n_sigma = self.n_components + (self.method == "thesis")
        for name, wide, narrow in (("sigma_position", 0.05, 0.01), ("sigma_angle", 0.3, 0.05)):
            if getattr(self, name) is None:
                value = tuple(wide if i < 2 else narrow for i in range(self.n_components))
                if self.method == "thesis":
                    value += (narrow,)
                object.__setattr__(self, name, value)
            else:
                object.__setattr__(self, name, tuple(float(v) for v in getattr(self, name)))
        if not isinstance(self.average_never_rises, bool):
            raise InvalidValueError(
                f"average_never_rises: expected True or False, got {self.average_never_rises!r}"
            )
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
            if len(value) != n_sigma or any(not s >= 0 for s in value):
                raise InvalidValueError(
                    f"{name}: expected {n_sigma} numbers >= 0 (method {self.method!r}, "
                    f"{self.n_components} components), got {value!r}"
                )
        if self.max_generations < 1 or self.max_iterations < 1 or self.max_line_search < 1:
            raise InvalidValueError(
                "max_generations, max_iterations, max_line_search: expected >= 1, got "
                f"{self.max_generations!r}, {self.max_iterations!r}, {self.max_line_search!r}"
            )
        for name in _OPTIONAL:
            value = getattr(self, name)
            if value is not None and not value > 0:
                unit = "" if name == "peak_mean_tolerance" else " Hz"
                raise InvalidValueError(f"{name}: expected None or > 0{unit}, got {value!r}")

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (for manifests and experiment tracking)."""
        return asdict(self)
