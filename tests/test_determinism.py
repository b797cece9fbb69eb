"""The evolution's results do not depend on the number of BLAS threads.

A process-pool or Dask worker runs BLAS single-threaded (Dask's nanny sets
``OPENBLAS_NUM_THREADS=1``), the main process of the threads runner does not; the database
must be the same bit for bit. Each case runs in a fresh interpreter with the thread count
set before numpy loads.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

_SCRIPT = """
import hashlib
import numpy as np
from pcaimit.case_study import bundled_demo_folder, find_capture_files, read_demonstrations
from pcaimit.case_study import retarget_demonstrations, set_up_case
from pcaimit.evolution import EvolutionConfig, make_offspring, offspring_tasks, Population
from pcaimit.reconstruction.lowpass import lowpass_operator
from pcaimit.robot import Arm
from pcaimit.workspace import load_workspace

arm = Arm.default()
files = find_capture_files(bundled_demo_folder("table"))[:6]
demos = retarget_demonstrations(read_demonstrations(files), arm)
setup = set_up_case("table", load_workspace("table"), demos, arm)
config = EvolutionConfig(max_iterations=3)
population = Population(setup.primitives, (None,) * setup.condition_sets.n_reachable, 0)
tasks, _ = offspring_tasks(population, setup.condition_sets, config, arm, setup.start)
h = hashlib.sha256(lowpass_operator(201, 0.02, 0.5).tobytes())
for task in tasks[:2]:
    result = make_offspring(task, config=config, arm=arm, dt=setup.dt)
    h.update(result.primitive.p.tobytes() if result.primitive else result.reason.encode())
print(h.hexdigest())
"""


def _digest(threads: int) -> str:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": str(threads), "OMP_NUM_THREADS": str(threads)}
    out = subprocess.run(
        [sys.executable, "-c", _SCRIPT], env=env, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout.strip().splitlines()[-1]


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="needs 2 cores for 2 BLAS threads")
def test_offspring_are_the_same_with_one_and_two_blas_threads():
    assert _digest(1) == _digest(2)
