"""Axis-angle matrices: pcaimit's Rodrigues formula (:func:`pcaimit.robot.rotations.
axis_angle_matrix`) against ``scipy.spatial.transform.Rotation.from_rotvec`` (issue 14
asked for the swap), at the sizes the forward kinematics uses: one matrix, one 201-step
trajectory of one joint, and a batch of 100 such trajectories. Prints the median time of
``--repeats`` calls and the largest difference of the matrices.

The swap was measured and not made: scipy is faster on batches, but its matrices differ
in the last bits (about 5e-16), the geometric IK amplifies that to 6e-9 m at the degenerate
postures of ``tests/test_robot_ik.py`` (tolerance 1e-9), and the evolution, whose optimiser
follows the torque cost's last bits, then ends elsewhere (table case: generation-1 average
53.21 -> 53.10, stop after 7 instead of 10 generations): the published results would
change for no gain in accuracy.

    python benchmarks/bench_rotations.py [--repeats 200]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import scipy
from scipy.spatial.transform import Rotation

from pcaimit.robot.rotations import axis_angle_matrix


def scipy_matrices(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """The same matrices through scipy (a rotation vector per angle)."""
    rotvec = np.multiply.outer(np.atleast_1d(angle), axis).reshape(-1, 3)
    return Rotation.from_rotvec(rotvec).as_matrix().reshape(*np.shape(angle), 3, 3)


def median_us(f, repeats: int) -> float:
    f()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return 1e6 * statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    print(f"scipy {scipy.__version__}, numpy {np.__version__}, median of {args.repeats} calls")
    print(f"{'rotations':>10} | {'Rodrigues [us]':>14} | {'scipy [us]':>10} | {'max |diff|':>10}")
    print(f"{'-' * 10}-|-{'-' * 14}-|-{'-' * 10}-|-{'-' * 10}")
    for shape in ((), (201,), (100, 201)):
        angle = rng.uniform(-np.pi, np.pi, shape)
        diff = np.abs(scipy_matrices(axis, angle) - axis_angle_matrix(axis, angle)).max()
        old = median_us(lambda a=angle: axis_angle_matrix(axis, a), args.repeats)
        new = median_us(lambda a=angle: scipy_matrices(axis, a), args.repeats)
        print(f"{int(np.prod(shape)):>10} | {old:>14.1f} | {new:>10.1f} | {diff:>10.1e}")


if __name__ == "__main__":
    main()
