"""``pcaimit generate``: one reaching motion from a database, optionally re-planned mid-way
(Eq. 2.13), written as CSV and as a Rerun recording."""

from __future__ import annotations

import argparse

from .parser import UsageError

__all__ = ["EXIT_INFEASIBLE", "generate_command"]

#: Exit status of a motion that was generated (and written) but is not feasible.
EXIT_INFEASIBLE = 1


def generate_command(args: argparse.Namespace) -> int:
    """Generate, print one line about the motion and where it was written.

    One or two motions take about a millisecond with the numpy path of the IK and the
    torque cost, while loading the compiled kernels costs a fresh process 0.8 s (numba's
    import and its disk cache) and 36 s on the first use after an install: unless
    ``PCAIMIT_KERNELS`` says otherwise, this command uses the numpy path (same results to
    1e-10, :mod:`pcaimit.robot.compiled_kernels`).
    """
    from pcaimit.robot.compiled_kernels import kernels_for

    with kernels_for("numpy"):  # for this command only: main() may run in a longer process
        return _generate(args)


def _generate(args: argparse.Namespace) -> int:
    import numpy as np

    from pcaimit.database import MotionDatabase, write_motion_csv

    if (args.change_at is None) != (args.new_target is None):
        raise UsageError("pcaimit generate: error: --change-at and --new-target go together")
    db = MotionDatabase.load(args.db)
    first = db.generate(np.array(args.target), q_E=args.q_e, nearest=args.nearest)
    motion = first
    if args.change_at is not None:
        if not 0.0 <= args.change_at <= float(first.t[-1]):
            raise UsageError(
                f"pcaimit generate: error: --change-at {args.change_at:g} s is outside the "
                f"motion (0 .. {first.t[-1]:g} s)"
            )
        motion = db.replan(first, args.change_at, np.array(args.new_target), nearest=args.nearest)
    if args.csv is not None:
        write_motion_csv(args.csv, motion, db.arm.joint_names)
    if args.rrd is not None:
        from ..recording import record_motion

        record_motion(
            motion,
            db,
            args.rrd,
            first=first if motion is not first else None,
            change_at=args.change_at,
        )
    end = motion.p[-1]
    cost = (
        "not computed"
        if motion.torque_cost != motion.torque_cost
        else (f"{motion.torque_cost:.3f} N^2 m^2 s")
    )
    print(
        f"motion to ({end[0]:.3f}, {end[1]:.3f}, {end[2]:.3f}) m, q_E {end[3]:.3f} rad: region "
        f"{motion.region}{' (nearest)' if motion.outside_workspace else ''}, "
        f"{'feasible' if motion.feasible else 'NOT FEASIBLE'}, torque cost {cost}, "
        f"{len(motion.t)} steps of {db.dt:g} s"
    )
    if not motion.feasible:
        bad = motion.unreachable_frames
        print(
            f"  {len(bad)} of {len(motion.t)} frames (t = {motion.t[bad[0]]:.2f}-"
            f"{motion.t[bad[-1]]:.2f} s) are beyond the arm's reach or joint limits; their "
            "joint angles are NaN in the CSV and the arm stops in the recording"
            + (
                "; the --q-e given may be out of reach here, try without it"
                if args.q_e is not None
                else ""
            )
        )
    for flag, path in (("csv", args.csv), ("rrd", args.rrd)):
        if path is not None:
            print(f"  {flag}: {path}" + (f"  (view: rerun {path})" if flag == "rrd" else ""))
    return 0 if motion.feasible else EXIT_INFEASIBLE
