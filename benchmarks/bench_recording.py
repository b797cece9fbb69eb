"""Writing one generated motion to a Rerun recording: frame by frame against columns (issue 14).

Before issue 14 each frame of a motion was logged with its own ``set_time`` and two ``log``
calls (a 4-point line strip of shoulder, elbow, wrist and hand, and its joints). Now the
arm is drawn from its URDF and each joint's whole trajectory goes out in one
:func:`rerun.send_columns` call. Rows: the old way; the new way for one motion with the
URDF loaded with it (:func:`pcaimit_flows.recording.log_arm_motion`, what ``pcaimit
generate --rrd`` writes); the new way as the review of a run writes its motions (one arm,
loaded once per recording, performs them one after another:
:func:`~pcaimit_flows.recording.send_joint_trajectory`). Every row also logs the wrist path
and the target. Each writer has its own ``.rrd`` file; the table gives the median over
``--repeats`` motions, flushed (encoded and written), as wall time and as the process's CPU
time (all threads; steadier on a shared machine).

    python benchmarks/bench_recording.py [--repeats 40]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import rerun as rr
from pcaimit_flows.recording import (
    arm_chain,
    log_arm_motion,
    log_motion_path,
    log_urdf,
    send_joint_trajectory,
)

from pcaimit.case_study import bundled_demo_folder, common_start
from pcaimit.database import MotionDatabase
from pcaimit.database.motion_database import Motion
from pcaimit.retargeting import retarget_folder
from pcaimit.robot import Arm
from pcaimit.robot.arm import DEFAULT_URDF
from pcaimit.workspace import load_workspace


def frame_by_frame(rec: rr.RecordingStream, entity: str, motion: Motion, arm: Arm) -> None:
    """The recording before issue 14: one ``set_time`` and two ``log`` calls per frame."""
    rec.log(f"{entity}/wrist_path", rr.LineStrips3D([motion.p[:, :3]]), static=True)
    rec.log(f"{entity}/target", rr.Points3D([motion.p[-1, :3]], radii=0.015), static=True)
    chain = arm_chain(arm, motion.q)
    for k, t in enumerate(motion.t):
        rec.set_time("time", duration=float(t))
        rec.log(f"{entity}/arm", rr.LineStrips3D([chain[k]], radii=0.008))
        rec.log(f"{entity}/joints", rr.Points3D(chain[k], radii=0.015))
    rec.reset_time()


def columns(rec: rr.RecordingStream, entity: str, motion: Motion, arm: Arm) -> None:
    """Now: the URDF arm, one ``send_columns`` per joint."""
    log_arm_motion(rec, entity, motion, arm.joint_names, DEFAULT_URDF, (200, 30, 30))


def columns_arm_loaded(rec: rr.RecordingStream, entity: str, motion: Motion, arm: Arm) -> None:
    """The trajectory and wrist path: the URDF logged once per recording (first call), as
    :func:`pcaimit_flows.recording.record_run` does (one arm performs every motion)."""
    tree = _TREES.get(id(rec))
    if tree is None:
        tree = _TREES[id(rec)] = log_urdf(rec, DEFAULT_URDF, "world/arm")
    log_motion_path(rec, entity, motion, (200, 30, 30))
    send_joint_trajectory(rec, tree, "world/arm", motion.t, motion.q, arm.joint_names)


_TREES: dict[int, object] = {}


def time_interleaved(writers, motion: Motion, arm: Arm, folder: Path, repeats: int):
    """Seconds per motion and writer; each writer has its own file and logs each repeat
    under its own entity, the writers take turns (so that the load of the machine, shared
    with other processes, hits them alike); a warm-up motion first."""
    streams = {}
    for name in writers:
        rec = rr.RecordingStream("bench", recording_id=name)
        rec.save(folder / f"{name}.rrd")
        streams[name] = rec
    times: dict[str, list[float]] = {name: [] for name in writers}
    cpu: dict[str, list[float]] = {name: [] for name in writers}
    try:
        for i in range(-1, repeats):
            for name, write in writers.items():
                streams[name].flush()
                t0, c0 = time.perf_counter(), time.process_time()
                write(streams[name], f"world/m{i + 1}", motion, arm)
                streams[name].flush()  # the encoding and writing of what was logged
                if i >= 0:
                    times[name].append(time.perf_counter() - t0)
                    cpu[name].append(time.process_time() - c0)
    finally:
        for rec in streams.values():
            rec.disconnect()
    return times, cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=40)
    args = parser.parse_args()
    arm = Arm.default()
    demos = retarget_folder(bundled_demo_folder("table"), arm)
    db = MotionDatabase.from_primitives(
        np.stack([d.p for d in demos]),
        load_workspace("table"),
        start=common_start(demos),
        dt=demos[0].dt,
        arm=arm,
    )
    motion = db.generate(np.array([0.35, -0.15, -0.25]))
    print(
        f"one motion of {len(motion.t)} steps, median of {args.repeats} runs, rerun-sdk {rr.__version__}"
    )
    writers = {
        "frame by frame (before)": frame_by_frame,
        "columns + loading the URDF": columns,
        "columns (the review's case)": columns_arm_loaded,
    }
    with tempfile.TemporaryDirectory() as tmp:
        rows, cpu = time_interleaved(writers, motion, arm, Path(tmp), args.repeats)
    before = statistics.median(rows["frame by frame (before)"])
    before_cpu = statistics.median(cpu["frame by frame (before)"])
    print(
        f"{'method':<28} | {'wall median [ms]':>16} | {'speed-up':>8} | "
        f"{'CPU median [ms]':>15} | {'speed-up':>8}"
    )
    print(f"{'-' * 28}-|-{'-' * 16}-|-{'-' * 8}-|-{'-' * 15}-|-{'-' * 8}")
    for name, times in rows.items():
        med, med_cpu = statistics.median(times), statistics.median(cpu[name])
        print(
            f"{name:<28} | {1e3 * med:>16.1f} | {before / med:>7.1f}x | "
            f"{1e3 * med_cpu:>15.1f} | {before_cpu / med_cpu:>7.1f}x"
        )


if __name__ == "__main__":
    main()
