"""How a :class:`~pcaimit.database.MotionDatabase` generates motions online (Chapter 4).

Recorded in the database manifest (``"online"``) and read back by ``MotionDatabase.load``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pcaimit.errors import DatabaseFormatError, InvalidValueError
from pcaimit.reconstruction.motion_basis import Prior

__all__ = ["OnlineSettings"]


@dataclass(frozen=True)
class OnlineSettings:
    """Settings of online generation.

    Attributes:
        n_components: principal components per dimension used by the ridge solve
            (Eq. 2.2: 3, the thesis's online number; at most the stored ones are used).
        prior: ``"ridge"`` (Eq. 2.10-2.12, the thesis) or ``"gaussian"`` (the clusters'
            gaussian priors, conditioned on start, target and zero end velocities).
        lam: ridge parameter of Eq. 2.10 (ridge only).
    """

    n_components: int = 3
    prior: Prior = "ridge"
    lam: float = 1e-2

    def __post_init__(self) -> None:
        if not isinstance(self.n_components, int) or self.n_components < 0:
            raise InvalidValueError(
                f"n_components: expected an integer >= 0, got {self.n_components!r}"
            )
        if self.prior not in ("ridge", "gaussian"):
            raise InvalidValueError(f"prior: expected 'ridge' or 'gaussian', got {self.prior!r}")
        if not self.lam >= 0.0:
            raise InvalidValueError(f"lam: expected a number >= 0, got {self.lam!r}")

    def as_dict(self) -> dict[str, Any]:
        """The manifest record."""
        return {
            "n_components": self.n_components,
            "prior": self.prior,
            "lam": self.lam,
            "q_E_rule": "1/d-weighted circular mean of the cluster's final q_E, snapped to "
            "the nearest reachable value of the 5-degree grid (as in the evolution)",
        }

    @classmethod
    def from_manifest(cls, record: Any, path: str | Path) -> OnlineSettings:
        """Read :meth:`as_dict` back; a file without the record gets the defaults."""
        if record is None:
            return cls()
        try:
            return cls(
                n_components=int(record["n_components"]),
                prior=record["prior"],
                lam=float(record["lam"]),
            )
        except (KeyError, TypeError, ValueError, InvalidValueError) as exc:
            raise DatabaseFormatError(path, "online", f"bad 'online' settings ({exc})") from None
