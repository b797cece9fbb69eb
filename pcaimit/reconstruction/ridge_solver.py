"""The ridge solve's cached operators for one basis (Eq. 2.10-2.13, ``lam="auto"``).

:class:`RidgeSolver` resolves ``lam`` (a number, ``0`` for the exact solve of Eq. 2.6, or
``"auto"``: leave-one-out, :mod:`~pcaimit.reconstruction.lambda_selection`) and the number
of components, and caches the generation operators
(:mod:`~pcaimit.reconstruction.operators`) and the re-planning gains
(:mod:`~pcaimit.reconstruction.replanning`) per setting. :class:`MotionBasis` holds one.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from pcaimit.errors import InvalidValueError, TooFewDemonstrationsError
from pcaimit.reconstruction.curve_fitting import CORRECTIONS, Correction
from pcaimit.reconstruction.lambda_selection import LamSelection, select_lam
from pcaimit.reconstruction.operators import GenerationOperator, build_operator
from pcaimit.reconstruction.replanning import SegmentGains

__all__ = ["RidgeSolver"]


class RidgeSolver:
    """Caches of the ridge solve of one basis.

    Args:
        mean: shape ``(n_steps, n_dims)``.
        components: shape ``(n_dims, n_components, n_steps)``.
        dt: grid period in [s].
        training: the demonstrations of the basis ``(n_demos, n_steps, n_dims)`` or None.
    """

    def __init__(
        self,
        mean: NDArray[np.float64],
        components: NDArray[np.float64],
        dt: float,
        training: NDArray[np.float64] | None,
    ) -> None:
        self.mean = mean
        self.components = components
        self.dt = dt
        self.training = training
        self.n_steps, self.n_dims = mean.shape
        self.n_components = components.shape[1]
        self.duration = (self.n_steps - 1) * dt
        self._operators: dict[tuple[float, str, int], GenerationOperator] = {}
        self._by_arguments: dict[tuple[Any, ...], GenerationOperator] = {}
        self._segments_by_arguments: dict[tuple[Any, ...], SegmentGains] = {}
        self._segments: dict[tuple[float, str, int], SegmentGains] = {}
        self._auto: dict[tuple[str, bool], LamSelection] = {}

    def select_lam(
        self, *, correction: Correction = "linear", zero_velocity: bool = False
    ) -> LamSelection:
        """Leave-one-out choice of ``lam`` and the number of components (cached).

        ``generate(..., lam="auto")`` uses ``select_lam(correction=correction)``, which
        scores the held-out demonstrations with their own velocities; pass
        ``zero_velocity=True`` and use the result's ``lam`` and ``n_used`` explicitly to
        tune for rest-to-rest motions. The first call costs a few tens of ms (one PCA per
        fold); see :mod:`pcaimit.reconstruction.lambda_selection`.
        """
        key = (correction, zero_velocity)
        if key not in self._auto:
            if self.training is None:
                raise TooFewDemonstrationsError(
                    "lam='auto' needs the demonstrations the basis was fitted on; this basis "
                    "was built from stored arrays without them"
                )
            self._auto[key] = select_lam(
                np.asarray(self.training),
                self.n_components,
                correction=correction,
                zero_velocity=zero_velocity,
            )
        return self._auto[key]

    def resolve(self, lam: Any, correction: str, n_components: int | None) -> tuple[float, int]:
        if correction not in CORRECTIONS:
            raise InvalidValueError(
                f"correction: expected one of {', '.join(CORRECTIONS)}, got {correction!r}"
            )
        n_used = self.n_components if n_components is None else int(n_components)
        if not 0 <= n_used <= self.n_components:
            raise InvalidValueError(
                f"n_components: expected 0..{self.n_components}, got {n_components!r}"
            )
        if isinstance(lam, str):
            if lam != "auto":
                raise InvalidValueError(f"lam: expected a number >= 0 or 'auto', got {lam!r}")
            sel = self.select_lam(correction=correction)  # type: ignore[arg-type]
            return sel.lam, min(sel.n_used, n_used) if n_components is not None else sel.n_used
        try:
            value = float(lam)
        except (TypeError, ValueError):
            raise InvalidValueError(f"lam: expected a number >= 0 or 'auto', got {lam!r}") from None
        if not np.isfinite(value) or value < 0.0:
            raise InvalidValueError(f"lam: expected a finite number >= 0 or 'auto', got {lam!r}")
        return value, n_used

    def operator(
        self,
        *,
        lam: float | str = 1e-2,
        correction: Correction = "linear",
        n_components: int | None = None,
    ) -> GenerationOperator:
        """The precomputed affine generation map of the ridge solve (cached per basis).

        ``lam=0`` is the exact solve (Eq. 2.6/2.7), ``lam > 0`` ridge (Eq. 2.10).
        """
        try:
            return self._by_arguments[(lam, correction, n_components)]
        except (KeyError, TypeError):
            pass
        key_lam, n_used = self.resolve(lam, correction, n_components)
        key = (key_lam, correction, n_used)
        op = self._operators.get(key)
        if op is None:
            op = build_operator(
                self.mean,
                self.components,
                lam=key_lam,
                correction=correction,
                n_used=n_used,
                duration=self.duration,
                dims=[str(k) for k in range(self.n_dims)],
            )
            self._operators[key] = op
        try:
            self._by_arguments[(lam, correction, n_components)] = op
        except TypeError:
            pass  # unhashable lam: resolved every call
        return op

    def segment_gains(self, lam: Any, correction: str, n_components: int | None) -> SegmentGains:
        """Re-planning gains for every change time (cached, see ``replanning``)."""
        try:
            return self._segments_by_arguments[(lam, correction, n_components)]
        except (KeyError, TypeError):
            pass
        key_lam, n_used = self.resolve(lam, correction, n_components)
        gains = self._segments.get((key_lam, correction, n_used))
        if gains is None:
            gains = SegmentGains.build(
                np.asarray(self.mean),
                np.asarray(self.components),
                lam=key_lam,
                correction=correction,
                n_used=n_used,
                dims=[str(k) for k in range(self.n_dims)],
            )
            self._segments[(key_lam, correction, n_used)] = gains
        try:
            self._segments_by_arguments[(lam, correction, n_components)] = gains
        except TypeError:
            pass
        return gains
