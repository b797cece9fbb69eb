"""Synthetic human reaching demonstrations: the bundled ``data/demos`` (SYNTHETIC data).

No public arm-reaching motion-capture set installs from a package registry, so the
demonstrations of the two case studies (Chapter 4: table, 16 reaches of 1.9-2.1 s; shelf
60 cm above the table, 21 reaches of 1.5-2.0 s; 50 Hz) are generated here. They are
*not* recordings of a person. Regenerate them with::

    python -m pcaimit.synthetic data/demos

Lab frame: x forward, y left, z up, in [m], origin at the centre of the subject's RIGHT
shoulder at rest. Right arm, upper arm 0.30 m, forearm 0.27 m. Every reach starts from
the same rest posture (arm hanging, elbow slightly bent, wrist at (0.08, -0.02, -0.55))
and ends at rest at its target. For one reach of duration ``T`` sampled at ``t_k``:

1. Time profile: ``tau = t / T`` warped by ``tau + a * tau * (1 - tau)`` (``a`` in
   [0, 0.15]: the speed peaks slightly before mid-reach, as in human reaches), then the
   minimum-jerk profile ``s = 10 tau^3 - 15 tau^4 + 6 tau^5`` (zero velocity and
   acceleration at both ends).
2. Wrist path: ``w = w_rest + s * (w_target - w_rest) + 4 s (1 - s) * k * |delta| * b``:
   the straight line plus a bulge of ``k`` in [0.03, 0.07] of the distance ``|delta|``
   along ``b``, the case's bulge direction (up for the table, forward for the shelf)
   tilted sideways by up to 25 degrees and made orthogonal to the reach direction.
3. Shoulder: the origin plus a smooth drift of a few mm with the reach (forward/up) and a
   slow sway (1-2 mm, 0.2-0.6 Hz), both zero at ``t = 0``.
4. Elbow: 2-link geometry from shoulder ``s``, wrist ``w`` and the swivel (elbow
   elevation) angle ``phi`` of docs/method.md Section 3.1: with ``n = (w - s)/D``, ``u`` the
   downward vertical projected onto the plane normal to ``n`` and ``v = n x u``,
   ``e = s + a n + r (cos(phi) u + sin(phi) v)``, ``a = (L1^2 - L2^2 + D^2) / (2 D)``,
   ``r = sqrt(L1^2 - a^2)``. So ``|e - s| = L1`` and ``|w - e| = L2`` exactly, and
   ``q_E(e) = phi``. ``phi`` goes smoothly (same profile ``s`` plus a small bump) from the
   rest value 0 (elbow lowest) to a final value that turns the elbow outward, away from
   the body (``v`` points to +y here, so outward is ``phi < 0``: -5 to -25 degrees for
   the table, -20 to -45 for the shelf). The elbow stays below or behind the hand.
5. Hand: THUMB and PINKY markers (2nd and 5th metacarpal heads) 7 cm beyond the wrist
   along the forearm axis and 3 cm either side of it, across the palm; the palm turns
   smoothly from "thumb forward" at rest to "thumb up and inward" at the target.
6. Measurement: white noise of 0.7 mm per coordinate on every marker, and 0-2 occlusion
   gaps of 2-8 frames per reach on random markers (hand markers most often), stored as
   invalid C3D points (residual -1); files in mm, as capture software writes them.

Targets (wrist positions) cover only part of each case's workspace (Fig. 3.6/3.7: the
demonstrations leave regions for the evolution to fill): table z ~ -0.28 m over
x in [0.28, 0.40], y in [-0.22, 0.00] (the workspace reaches x 0.46, y -0.32); shelf at
three heights z ~ 0.27/0.32/0.37 m, x in [0.25, 0.36], y in [-0.25, 0.12]. Every target
is at most 0.53 m from the shoulder (the elbow stays bent) and every wrist path keeps at
least 0.16 m from it (elbow flexion below ~150 degrees).

All randomness comes from the ``numpy.random.Generator`` passed in; :func:`write_demos`
derives one generator per case from its seed, so the files are the same, bit for bit, for
the same seed.
"""

from __future__ import annotations

import argparse
import csv
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from pcaimit.errors import InvalidValueError
from pcaimit.mocap.c3d import write_c3d
from pcaimit.mocap.marker_set import MarkerSet
from pcaimit.synthetic.reach_cases import SHELF_CASE, TABLE_CASE, ReachCase
from pcaimit.synthetic.reach_geometry import HUMAN_ARM, ArmGeometry, elbow_from_swivel, minimum_jerk

__all__ = [
    "DEFAULT_SEED",
    "MARKER_NAMES",
    "SyntheticDemo",
    "generate_case",
    "main",
    "synthesise_reach",
    "write_demos",
]

#: Seed of the bundled files.
DEFAULT_SEED = 20150301
#: Marker labels of the bundled files (what :data:`DEFAULT_MARKER_MAP` expects).
MARKER_NAMES: tuple[str, ...] = ("SHOULDER", "ELBOW", "WRIST", "THUMB", "PINKY")
_GAP_WEIGHTS = np.array([0.05, 0.2, 0.15, 0.3, 0.3])  # per marker, same order


@dataclass(frozen=True)
class SyntheticDemo:
    """One generated reach.

    Attributes:
        markers: what the capture system "saw": noise and gaps (NaN), in [m].
        truth: the noiseless, gap-free marker positions, in [m].
        target: the final wrist position (without noise), shape ``(3,)`` in [m].
        swivel: the swivel angle ``phi`` per frame in [rad], shape ``(n_frames,)``.
    """

    markers: MarkerSet
    truth: MarkerSet
    target: NDArray[np.float64] = field(repr=False)
    swivel: NDArray[np.float64] = field(repr=False)

    @property
    def duration(self) -> float:
        """Completion time in [s]."""
        return self.markers.duration


def _unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _palm_angle(f: NDArray[np.float64], m: NDArray[np.float64], want: NDArray[np.float64]) -> float:
    """Angle of ``want`` (projected normal to ``f``) in the basis ``m``, ``f x m``."""
    return float(np.arctan2(want @ np.cross(f, m), want @ m))


def synthesise_reach(
    target: NDArray[np.float64],
    duration: float,
    rng: np.random.Generator,
    *,
    case: ReachCase = TABLE_CASE,
    arm: ArmGeometry = HUMAN_ARM,
    rate: float = 50.0,
    noise: float = 0.0007,
    name: str = "synthetic",
) -> SyntheticDemo:
    """One reach from the rest posture to ``target`` (steps 1-6 of the module docstring).

    Args:
        target: final wrist position, shape ``(3,)`` in [m] (shoulder at the origin).
        duration: completion time ``T`` in [s]; ``round(T * rate) + 1`` frames.
        rng: the only source of randomness.
        case: gives the bulge direction and the final swivel range.
        arm: proportions and rest posture.
        rate: frame rate in [Hz].
        noise: standard deviation of the marker noise per coordinate in [m].
        name: used in the ``source`` of the returned sets.

    Returns:
        :class:`SyntheticDemo`.

    Raises:
        InvalidValueError: the path leaves the arm's comfortable range (the caller draws
            again).
    """
    n_frames = round(duration * rate) + 1
    t = np.arange(n_frames) / rate
    tau = t / t[-1]
    tau = tau + rng.uniform(0.0, 0.15) * tau * (1.0 - tau)
    s = minimum_jerk(tau)
    bump = 4.0 * s * (1.0 - s)
    w0 = np.asarray(arm.rest_wrist, dtype=np.float64)
    delta = np.asarray(target, dtype=np.float64) - w0
    along = delta / np.linalg.norm(delta)
    tilt = np.deg2rad(rng.uniform(-25.0, 25.0))
    side = _unit(np.cross(along, np.asarray(case.bulge, dtype=np.float64)))
    preferred = np.cos(tilt) * np.asarray(case.bulge) + np.sin(tilt) * side
    b = _unit(preferred - (preferred @ along) * along)
    k = rng.uniform(0.03, 0.07)
    wrist = w0 + s[:, None] * delta + (bump * k * np.linalg.norm(delta))[:, None] * b

    drift = np.array([0.004, -0.001, 0.003]) * rng.uniform(0.5, 1.5, size=3)
    sway_dir = _unit(rng.normal(size=3))
    sway = rng.uniform(0.001, 0.002) * np.sin(2.0 * np.pi * rng.uniform(0.2, 0.6) * t)
    shoulder = s[:, None] * drift + sway[:, None] * sway_dir

    dist = np.linalg.norm(wrist - shoulder, axis=1)
    if dist.min() < 0.16 or dist.max() > max(float(np.linalg.norm(w0)), case.max_reach) + 0.005:
        raise InvalidValueError(f"{name}: wrist path leaves the comfortable range")
    # v = n x u points to +y (towards the body) here, so the outward swivel of the
    # right arm is negative.
    phi_end = -np.deg2rad(rng.uniform(*case.end_swivel_deg))
    swivel = arm.rest_swivel + (phi_end - arm.rest_swivel) * s
    swivel = swivel - np.deg2rad(rng.uniform(0.0, 5.0)) * bump
    elbow = elbow_from_swivel(shoulder, wrist, swivel, arm.upper_arm, arm.forearm)
    if ((elbow[:, 2] > wrist[:, 2]) & (elbow[:, 0] > wrist[:, 0])).any():
        raise InvalidValueError(f"{name}: elbow above and in front of the hand")

    f = _unit(wrist - elbow)
    m = _unit(np.cross(elbow - shoulder, wrist - elbow))
    g = np.cross(f, m)
    psi0 = _palm_angle(f[0], m[0], np.array([1.0, 0.0, 0.0]))
    psi1 = _palm_angle(f[-1], m[-1], _unit(np.array([0.0, 0.5, 1.0])))
    psi = psi0 + np.angle(np.exp(1j * (psi1 - psi0))) * s
    across = np.cos(psi)[:, None] * m + np.sin(psi)[:, None] * g
    knuckles = wrist + arm.hand_length * f
    thumb = knuckles + arm.hand_half_width * across
    pinky = knuckles - arm.hand_half_width * across

    clean = np.stack([shoulder, elbow, wrist, thumb, pinky], axis=1)
    measured = clean + rng.normal(scale=noise, size=clean.shape)
    n_gaps = int(rng.integers(0, 3))
    taken: list[tuple[int, int, int]] = []
    while len(taken) < n_gaps:
        col = int(rng.choice(len(MARKER_NAMES), p=_GAP_WEIGHTS))
        length = int(rng.integers(2, 9))
        start = int(rng.integers(3, n_frames - 3 - length))
        if any(c == col and start < b1 + 2 and b0 < start + length + 2 for c, b0, b1 in taken):
            continue
        taken.append((col, start, start + length))
        measured[start : start + length, col] = np.nan
    source = Path(f"<synthetic {name}>")
    return SyntheticDemo(
        markers=MarkerSet(MARKER_NAMES, measured, rate, source),
        truth=MarkerSet(MARKER_NAMES, clean, rate, source),
        target=np.asarray(target, dtype=np.float64),
        swivel=swivel,
    )


def _targets(case: ReachCase, rng: np.random.Generator) -> NDArray[np.float64]:
    """Wrist targets spread over the case's box: stratified along y (and over levels)."""
    lo, hi = np.asarray(case.target_low), np.asarray(case.target_high)
    cells = case.lateral_cells
    out = np.empty((case.n_demos, 3))
    for i in range(case.n_demos):
        cell = i % cells
        for _ in range(1000):
            y = lo[1] + (hi[1] - lo[1]) * (cell + rng.uniform()) / cells
            x = rng.uniform(lo[0], hi[0])
            if case.levels:
                z = case.levels[(i // cells) % len(case.levels)] + rng.uniform(-0.01, 0.01)
            else:
                z = rng.uniform(lo[2], hi[2])
            p = np.array([x, y, z])
            if np.linalg.norm(p) <= case.max_reach:
                out[i] = p
                break
        else:  # pragma: no cover - the boxes above are reachable
            raise InvalidValueError(f"{case.name}: no reachable target in cell {cell}")
    return out[rng.permutation(case.n_demos)]


def generate_case(
    case: ReachCase,
    rng: np.random.Generator,
    *,
    arm: ArmGeometry = HUMAN_ARM,
    rate: float = 50.0,
    noise: float = 0.0007,
) -> tuple[SyntheticDemo, ...]:
    """All demonstrations of one case study.

    Args:
        case: :data:`TABLE_CASE`, :data:`SHELF_CASE` or another :class:`ReachCase`.
        rng: the only source of randomness (same state, same demonstrations).
        arm: proportions and rest posture.
        rate: frame rate in [Hz].
        noise: marker noise (standard deviation per coordinate) in [m].

    Returns:
        ``case.n_demos`` :class:`SyntheticDemo`, in file order.
    """
    demos = []
    for i, target in enumerate(_targets(case, rng)):
        name = f"{case.name}/demo_{i + 1:02d}"
        for _ in range(100):
            duration = rng.uniform(*case.duration_range)
            duration = float(np.clip(round(duration * rate) / rate, *case.duration_range))
            try:
                demo = synthesise_reach(
                    target, duration, rng, case=case, arm=arm, rate=rate, noise=noise, name=name
                )
            except InvalidValueError:
                continue
            break
        else:  # pragma: no cover
            raise InvalidValueError(f"{name}: no comfortable path found")
        demos.append(demo)
    return tuple(demos)


def write_demos(
    root: str | Path,
    *,
    seed: int = DEFAULT_SEED,
    cases: Sequence[ReachCase] = (TABLE_CASE, SHELF_CASE),
) -> tuple[Path, ...]:
    """Generate and write the bundled demonstrations as C3D files (in mm).

    Writes ``root/<case>/demo_NN.c3d`` and ``root/manifest.csv`` (case, file, completion
    time, target, final swivel, number of gap frames).

    Args:
        root: destination folder (``data/demos`` for the bundled files).
        seed: seed of ``numpy.random.default_rng``; one child generator per case
            (``rng.spawn``), so a case does not change when another one does.
        cases: the case studies to generate.

    Returns:
        the C3D paths written.
    """
    root = Path(root)
    rngs = np.random.default_rng(seed).spawn(len(cases))
    paths: list[Path] = []
    rows: list[list[str]] = []
    for case, rng in zip(cases, rngs, strict=True):
        for i, demo in enumerate(generate_case(case, rng)):
            path = write_c3d(root / case.name / f"demo_{i + 1:02d}.c3d", demo.markers)
            paths.append(path)
            gaps = int(np.isnan(demo.markers.positions[:, :, 0]).sum())
            rows.append(
                [case.name, path.relative_to(root).as_posix(), f"{demo.duration:.2f}"]
                + [f"{v:.4f}" for v in demo.target]
                + [f"{np.rad2deg(demo.swivel[-1]):.1f}", str(gaps)]
            )
    with (root / "manifest.csv").open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(
            [
                "case",
                "file",
                "duration_s",
                "target_x_m",
                "target_y_m",
                "target_z_m",
                "final_swivel_deg",
                "gap_frames",
            ]
        )
        writer.writerows(rows)
    return tuple(paths)


def main(argv: Sequence[str] | None = None) -> None:
    """Command line: ``python -m pcaimit.synthetic ROOT [--seed N]``."""
    parser = argparse.ArgumentParser(description="Write the synthetic demonstrations.")
    parser.add_argument("root", type=Path, help="destination folder, e.g. data/demos")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED)
    args = parser.parse_args(argv)
    paths = write_demos(args.root, seed=args.seed)
    print(f"wrote {len(paths)} synthetic demonstrations under {args.root} (seed {args.seed})")
