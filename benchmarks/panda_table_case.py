"""The table case (Chapter 4, Case 1) on the bundled Panda-like arm, end to end.

Run: ``.venv/bin/python benchmarks/panda_table_case.py [--out DIR] [--max-generations N]``

Uses the bundled table demonstrations retargeted onto ``Arm.bundled("panda")`` and the
workspace ``data/workspaces/table_panda.json`` (the table case placed in the Panda's
reach). The Panda's hanging shoulder needs more retargeting iterations than HRP-2's
(``RetargetConfig(iterations=400)``: with the default 100 one frame of ``demo_14``
stops at cost 5e-4, a slow fit rather than a bad one).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from pcaimit.bundled_data import bundled_path
from pcaimit.case_study import bundled_demo_folder, chapter4_table, run_case, write_case_outputs
from pcaimit.evolution import EvolutionConfig
from pcaimit.retargeting import RetargetConfig
from pcaimit.robot import Arm


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("panda-table"))
    parser.add_argument("--max-generations", type=int, default=None)
    args = parser.parse_args()
    config = EvolutionConfig()
    if args.max_generations is not None:
        config = EvolutionConfig(max_generations=args.max_generations)
    result = run_case(
        str(bundled_path("workspaces", "table_panda.json")),
        arm=Arm.bundled("panda"),
        config=config,
        demos_dir=bundled_demo_folder("table"),
        retargeting=RetargetConfig(iterations=400),
    )
    outputs = write_case_outputs(result, args.out)
    print(chapter4_table([result]))
    print(f"stop: {result.evolution.stop_reason}")
    print(f"written: {outputs}")
    print(f"load average during the run: {os.getloadavg()}")


if __name__ == "__main__":
    main()
