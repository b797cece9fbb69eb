"""The evolutionary process of the movement-primitive database (thesis Chapter 3).

| module | thesis |
|---|---|
| ``config`` | the settings of Sections 3.2-3.4 |
| ``population`` | primitives, condition-set slots, survivor bookkeeping (3.2.1-3.2.4) |
| ``offspring`` | one offspring by optimisation, Eq. 3.2-3.6 (``method="pcaimit"``) |
| ``thesis_offspring`` | Eq. 3.2-3.6 as written (``method="thesis"``) |
| ``generation`` | one generation (3.3) and the termination rule (3.2.5) |
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from pcaimit.evolution.config import EvolutionConfig

if TYPE_CHECKING:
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
    from pcaimit.evolution.offspring import (
        OffspringResult,
        OffspringTask,
        load_offspring_kernels,
        make_offspring,
    )
    from pcaimit.evolution.population import Population, Primitive

#: Where each name lives: imported on first use (PEP 562), so that reading the settings
#: (``EvolutionConfig``, e.g. for a command's help) does not import scipy.optimize (1 s).
_HOME = {
    **dict.fromkeys(
        (
            "CostRise",
            "EvolutionResult",
            "GenerationCallback",
            "GenerationOutcome",
            "GenerationReport",
            "MapFunction",
            "OffspringPlan",
            "evolve",
            "evolve_generation",
            "offspring_tasks",
            "select_survivors",
            "termination_reason",
        ),
        "generation",
    ),
    **dict.fromkeys(
        ("OffspringResult", "OffspringTask", "load_offspring_kernels", "make_offspring"),
        "offspring",
    ),
    **dict.fromkeys(("Population", "Primitive"), "population"),
}


def __getattr__(name: str) -> Any:
    home = _HOME.get(name)
    if home is None:
        raise AttributeError(f"module 'pcaimit.evolution' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"pcaimit.evolution.{home}"), name)
    globals()[name] = value
    return value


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
    "load_offspring_kernels",
    "make_offspring",
    "offspring_tasks",
    "select_survivors",
    "termination_reason",
]


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
