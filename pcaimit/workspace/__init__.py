"""Workspace, regions and condition sets of the evolution (Sections 3.2-3.3, Fig. 3.6/3.7)."""

from pcaimit.workspace.cases import case_names, load_workspace
from pcaimit.workspace.condition_sets import ConditionSets, find_condition_sets
from pcaimit.workspace.regions import Box, ConditionPoints, RegionLookup, Workspace

__all__ = [
    "Box",
    "ConditionPoints",
    "ConditionSets",
    "RegionLookup",
    "Workspace",
    "case_names",
    "find_condition_sets",
    "load_workspace",
]
