"""The movement-primitive database while it evolves: demonstrations plus condition-set slots.

Demonstrations are fixed (never replaced, METHOD.md). Each reachable condition set has a
slot that is empty until an offspring fills it and is overwritten only by a cheaper one
(survivor selection, Section 3.2.4).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

__all__ = ["Population", "Primitive"]


@dataclass(frozen=True)
class Primitive:
    """One robot motion of the database.

    Attributes:
        p: augmented trajectory ``[x, y, z, q_E]``, shape ``(n_steps, 4)``, [m] and [rad].
        q: joint trajectory (inverse kinematics of ``p``), shape ``(n_steps, 7)`` [rad].
        cost: torque cost of Eq. 3.4 in [N^2 m^2 s].
        origin: ``"demonstration"`` or ``"offspring"``.
        generation: 0 for demonstrations, else the generation that produced it.
        label: the demonstration's source, or ``"cs<index>"`` for a condition set.
    """

    p: NDArray[np.float64]
    q: NDArray[np.float64]
    cost: float
    origin: str
    generation: int
    label: str

    def __post_init__(self) -> None:
        self.p.setflags(write=False)
        self.q.setflags(write=False)

    @property
    def target(self) -> NDArray[np.float64]:
        """Final augmented position, shape ``(4,)``."""
        return self.p[-1]


@dataclass(frozen=True)
class Population:
    """Demonstrations and the condition-set slots at the end of a generation.

    Attributes:
        demonstrations: the retargeted demonstrations as primitives.
        slots: one entry per reachable condition set, ``None`` while empty.
        generation: number of generations run so far (0: only demonstrations).
    """

    demonstrations: tuple[Primitive, ...]
    slots: tuple[Primitive | None, ...]
    generation: int = 0

    @property
    def primitives(self) -> tuple[Primitive, ...]:
        """Demonstrations followed by the filled slots."""
        return self.demonstrations + tuple(s for s in self.slots if s is not None)

    @property
    def targets(self) -> NDArray[np.float64]:
        """Final augmented positions of :attr:`primitives`, shape ``(n, 4)``."""
        return np.array([p.target for p in self.primitives])

    @property
    def average_cost(self) -> float:
        """Mean torque cost over all primitives (Fig. 4.3), [N^2 m^2 s]."""
        return float(np.mean([p.cost for p in self.primitives]))

    @property
    def coverage(self) -> float:
        """Fraction of the condition sets that hold a primitive."""
        return sum(s is not None for s in self.slots) / max(len(self.slots), 1)

    def with_slots(self, slots: tuple[Primitive | None, ...], generation: int) -> Population:
        """A new population with other slots (the demonstrations are kept)."""
        return replace(self, slots=slots, generation=generation)
