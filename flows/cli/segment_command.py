"""``pcaimit segment``: split long captures into one file per rest-to-rest reach.

A real recording often holds several reaches; the pipeline takes one reach per file. Each
reach is found by wrist speed (:func:`pcaimit.mocap.segment_reaches`, thresholds in
:class:`pcaimit.mocap.SegmentationConfig`) and written as ``<stem>_reachNN.c3d``
(:func:`pcaimit.mocap.write_segments`), which ``pcaimit run --demos`` reads.
"""

from __future__ import annotations

import argparse

__all__ = ["segment_command"]


def segment_command(args: argparse.Namespace) -> int:
    """Segment every file, print what was found, write the reach files."""
    from pcaimit.mocap import (
        SegmentationConfig,
        read_arm_markers,
        read_markers,
        segment_reaches,
        write_segments,
    )

    from .run_command import _marker_map

    marker_map = _marker_map(args.marker_map)
    config = SegmentationConfig(
        rest_speed=args.rest_speed,
        min_rest=args.min_rest,
        min_duration=args.min_duration,
        min_distance=args.min_distance,
        pad=args.pad,
    )
    total = 0
    for path in args.files:
        arm = read_arm_markers(path, marker_map=marker_map, max_gap=args.max_gap)
        reaches = segment_reaches(arm.wrist, arm.rate, config)
        written = write_segments(read_markers(path), reaches, args.out)
        print(f"{path}: {len(reaches)} reach(es)")
        for reach, out in zip(reaches, written, strict=True):
            print(f"  {out}: {reach.describe()}")
        total += len(written)
    print(f"wrote {total} file(s) to {args.out}; run them with pcaimit run --demos {args.out}")
    return 0
