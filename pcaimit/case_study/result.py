"""What a case study produced: :class:`CaseSetup` (its inputs) and :class:`CaseStudyResult`."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from pcaimit.case_study.demonstrations import common_start
from pcaimit.database import MotionDatabase
from pcaimit.evolution import EvolutionResult, Primitive
from pcaimit.human_likeness import HumanLikenessSummary, generation_summary, human_likeness
from pcaimit.retargeting import RetargetedDemo
from pcaimit.workspace import ConditionSets
from pcaimit.workspace.regions import Workspace

__all__ = ["CaseSetup", "CaseStudyResult"]


@dataclass(frozen=True)
class CaseSetup:
    """Everything the evolution of a case starts from.

    Attributes:
        case: the case's name (``"table"``, ``"shelf"`` or a workspace file's stem).
        workspace: its workspace (regions, furniture).
        demos: the retargeted demonstrations.
        primitives: the demonstrations as primitives (generation 0).
        condition_sets: all condition sets of the workspace with their reachability.
    """

    case: str
    workspace: Workspace
    demos: tuple[RetargetedDemo, ...]
    primitives: tuple[Primitive, ...]
    condition_sets: ConditionSets

    @property
    def start(self) -> NDArray[np.float64]:
        """The common start of every motion, shape ``(4,)`` (:func:`common_start`)."""
        return common_start(self.demos)

    @property
    def dt(self) -> float:
        """Sampling period of the primitives in [s]."""
        return self.demos[0].dt


@dataclass(frozen=True)
class CaseStudyResult:
    """Everything one case produced.

    Attributes:
        case: the case's name.
        workspace: the case's workspace.
        demos: the retargeted demonstrations.
        condition_sets: all condition sets with their reachability.
        evolution: populations and reports per generation.
        database: the exported clustered database.
        seconds: wall time per stage in [s] (ingestion, evolution, export, total).
    """

    case: str
    workspace: Workspace
    demos: tuple[RetargetedDemo, ...]
    condition_sets: ConditionSets
    evolution: EvolutionResult
    database: MotionDatabase
    seconds: dict[str, float] = field(default_factory=dict)

    @property
    def torque_curve(self) -> list[float]:
        """Average torque cost of the database per generation, generation 0 first (Fig. 4.3).

        While the evolution spreads to farther condition sets this average can rise even
        though every accepted offspring is cheaper than its predecessor; see
        :attr:`torque_curve_like_for_like`.
        """
        return [p.average_cost for p in self.evolution.history]

    @property
    def torque_curve_like_for_like(self) -> list[float]:
        """Average cost over the demonstrations and the condition sets filled in generation 1,
        per generation from 1 on: the same primitives, so the effect of the optimisation
        without that of the growing coverage."""
        hist = self.evolution.history
        if len(hist) < 2:
            return []
        keep = [j for j, s in enumerate(hist[1].slots) if s is not None]
        out = []
        for pop in hist[1:]:
            costs = [d.cost for d in pop.demonstrations]
            costs += [pop.slots[j].cost for j in keep]  # type: ignore[union-attr]
            out.append(float(np.mean(costs)))
        return out

    @property
    def demonstration_trajectories(self) -> NDArray[np.float64]:
        """The demonstrations' augmented trajectories, shape ``(n_demos, n_steps, 4)``."""
        return np.stack([d.p for d in self.demos])

    def demonstrations_human_likeness(self) -> HumanLikenessSummary:
        """Medians of the human-likeness measures over the demonstrations (the reference)."""
        D = self.demonstration_trajectories
        return human_likeness(D, self.demos[0].dt, demonstrations=D).summary()

    def human_likeness_per_generation(self) -> list[HumanLikenessSummary]:
        """Medians over the offspring each kept generation put into the database,
        generation 1 first (:func:`pcaimit.human_likeness.generation_summary`)."""
        D = self.demonstration_trajectories
        dt = self.demos[0].dt
        return [
            generation_summary(pop, pop.generation, dt, demonstrations=D)
            for pop in self.evolution.history[1:]
        ]
