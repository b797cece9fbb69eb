"""Settings of the retargeting (Section 3.1, Appendix A): weights, smoothing, grid, solver.

The thesis gives no values for the weights ``W_1..W_9`` and ``W10`` of Eq. A.1; the
defaults weight every position coordinate and the elbow term alike. The case studies put
every demonstration on a 4 s grid of 201 steps (Eq. 3.1).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from pcaimit.errors import InvalidValueError
from pcaimit.retargeting.scaled_model import check_rotation

__all__ = ["RetargetConfig"]


@dataclass(frozen=True)
class RetargetConfig:
    """Settings of :func:`retarget`.

    Attributes:
        weights: ``W_1..W_9`` of Eq. A.2 (wrist xyz, thumb xyz, pinky xyz), shape ``(9,)``,
            non-negative, in [1/m^2]; default all 1 (the thesis gives no values).
        elbow_weight: ``W10`` of Eq. A.1, weight of the elbow-direction term, >= 0.
        max_gap: longest occlusion gap filled, in frames.
        smoothing: cut-off frequency ``f_c`` of the smoothing spline in [Hz] (gain 1/2
            there; default 6 Hz, above the content of a 1.5-2 s reach and below optical
            noise), ``"gcv"`` to choose ``lam`` by generalised cross-validation per
            coordinate (15 times slower), or None for no smoothing.
        scale_hand_width: scale the hand width by its own ratio (see
            :mod:`pcaimit.retargeting.scaled_model`).
        n_steps: samples of the common grid (Eq. 3.1), >= 3.
        duration: duration of the common grid in [s]; None keeps the recording's own.
        iterations: most Levenberg-Marquardt iterations per frame, >= 1 (a bundled arm
            names what it needs: ``pcaimit.robot.bundled_arms``, ``retarget_iterations``).
        tolerance: convergence threshold on the step, max-norm in [rad], > 0.
        cost_tolerance: also converged when a step lowers ``f`` (Eq. A.1) by less than
            this fraction, in [0, 1).
        base_from_lab: rotation ``(3, 3)`` from the capture's lab axes to the arm base
            axes (see :func:`pcaimit.retargeting.scaled_model.base_from_lab_axes`); None: the lab
            axes already are x forward, y left, z up.
    """

    weights: tuple[float, ...] = (1.0,) * 9
    elbow_weight: float = 1.0
    max_gap: int = 10
    smoothing: float | Literal["gcv"] | None = 6.0
    scale_hand_width: bool = True
    n_steps: int = 201
    duration: float | None = 4.0
    iterations: int = 100
    tolerance: float = 1e-6
    cost_tolerance: float = 1e-6
    base_from_lab: tuple[tuple[float, float, float], ...] | None = None

    def __post_init__(self) -> None:
        weights = tuple(float(w) for w in np.asarray(self.weights, dtype=np.float64).ravel())
        if len(weights) != 9 or not all(np.isfinite(w) and w >= 0.0 for w in weights):
            raise InvalidValueError(
                f"RetargetConfig.weights: expected 9 finite weights >= 0, got {self.weights!r}"
            )
        if sum(weights[:3]) == 0.0:
            raise InvalidValueError("RetargetConfig.weights: the wrist weights W_1..W_3 are all 0")
        object.__setattr__(self, "weights", weights)
        w10 = float(self.elbow_weight)
        if not np.isfinite(w10) or w10 < 0.0:
            raise InvalidValueError(
                "RetargetConfig.elbow_weight: expected a finite W10 >= 0, got "
                f"{self.elbow_weight!r}"
            )
        object.__setattr__(self, "elbow_weight", w10)
        for name, low in (("max_gap", 0), ("n_steps", 3), ("iterations", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
                raise InvalidValueError(
                    f"RetargetConfig.{name}: expected an integer >= {low}, got {value!r}"
                )
            object.__setattr__(self, name, int(value))
        if self.smoothing is not None and self.smoothing != "gcv":
            lam = self.smoothing
            if isinstance(lam, str | bool) or not np.isfinite(lam) or lam <= 0.0:
                raise InvalidValueError(
                    "RetargetConfig.smoothing: expected 'gcv', None or a cut-off > 0 Hz, "
                    f"got {lam!r}"
                )
            object.__setattr__(self, "smoothing", float(lam))
        if self.duration is not None and not (np.isfinite(self.duration) and self.duration > 0):
            raise InvalidValueError(
                f"RetargetConfig.duration: expected None or a duration > 0 s, got {self.duration!r}"
            )
        if not (np.isfinite(self.cost_tolerance) and 0.0 <= self.cost_tolerance < 1.0):
            raise InvalidValueError(
                "RetargetConfig.cost_tolerance: expected a fraction in [0, 1), got "
                f"{self.cost_tolerance!r}"
            )
        if self.base_from_lab is not None:
            R = check_rotation(self.base_from_lab, "RetargetConfig.base_from_lab")
            object.__setattr__(self, "base_from_lab", tuple(tuple(row) for row in R.tolist()))
        if not (np.isfinite(self.tolerance) and self.tolerance > 0.0):
            raise InvalidValueError(
                "RetargetConfig.tolerance: expected a step tolerance > 0 rad, got "
                f"{self.tolerance!r}"
            )
