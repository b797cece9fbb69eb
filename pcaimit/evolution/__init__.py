"""The evolutionary process of the movement-primitive database (thesis Chapter 3).

| module | thesis |
|---|---|
| ``config`` | the settings of Sections 3.2-3.4 |
| ``population`` | primitives, condition-set slots, survivor bookkeeping (3.2.1-3.2.4) |
| ``offspring`` | one offspring by optimisation, Eq. 3.2-3.6 (``method="pcaimit"``) |
| ``thesis_offspring`` | Eq. 3.2-3.6 as written (``method="thesis"``) |
| ``generation`` | one generation (3.3) and the termination rule (3.2.5) |
"""

from pcaimit.evolution.config import EvolutionConfig
from pcaimit.evolution.generation import (
    CostRise,
    EvolutionResult,
    GenerationCallback,
    GenerationOutcome,
    GenerationReport,
    MapFunction,
    OffspringPlan,
    evolve,
    evolve_generation,
    offspring_tasks,
    select_survivors,
    termination_reason,
)
from pcaimit.evolution.offspring import OffspringResult, OffspringTask, make_offspring
from pcaimit.evolution.population import Population, Primitive

__all__ = [
    "CostRise",
    "EvolutionConfig",
    "EvolutionResult",
    "GenerationCallback",
    "GenerationOutcome",
    "GenerationReport",
    "MapFunction",
    "OffspringPlan",
    "OffspringResult",
    "OffspringTask",
    "Population",
    "Primitive",
    "evolve",
    "evolve_generation",
    "make_offspring",
    "offspring_tasks",
    "select_survivors",
    "termination_reason",
]
