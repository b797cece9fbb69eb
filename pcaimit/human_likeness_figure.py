"""Human-likeness per generation beside Fig. 4.3 (matplotlib Figure API, no pyplot).

:func:`human_likeness_figure` draws, per measure, the median over each generation's kept
offspring, with the demonstrations' median and the online check's median as horizontal
lines; the first panel is the torque cost, as in Fig. 4.3.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from pcaimit.human_likeness import HumanLikenessSummary

__all__ = ["human_likeness_figure"]

_PANELS = (
    ("sparc_median", "SPARC (closer to 0 is smoother)"),
    ("speed_peaks_median", "speed peaks above 10 %"),
    ("peak_mean_speed_median", "peak / mean speed"),
    ("log_jerk_median", "log dimensionless jerk"),
)


def human_likeness_figure(
    torque: Mapping[str, Sequence[float]],
    generations: Mapping[str, Sequence[HumanLikenessSummary]],
    *,
    demonstrations: Mapping[str, HumanLikenessSummary],
    online: Mapping[str, HumanLikenessSummary] | None = None,
) -> Any:
    """Torque cost and the four human-likeness medians per generation.

    Args:
        torque: ``{label: torque_avg per generation, generation 0 first}`` [N^2 m^2 s].
        generations: ``{label: summary per generation, generation 1 first}``
            (:func:`pcaimit.human_likeness.generation_summary`).
        demonstrations: ``{label: summary of the demonstrations}`` (dashed lines).
        online: ``{label: summary of the online check's motions}`` (dotted lines).

    Returns:
        a :class:`matplotlib.figure.Figure`; save it with ``fig.savefig(...)``.
    """
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    from pcaimit.figures import fixed_margins

    fig = Figure(figsize=(15, 3.2))
    fixed_margins(fig, 1, 1 + len(_PANELS), left=0.6, bottom=0.5, top=0.35)
    axes = fig.subplots(1, 1 + len(_PANELS))
    for label, curve in torque.items():
        axes[0].plot(range(len(curve)), curve, marker="o", label=label)
    axes[0].set_title("average torque cost (Fig. 4.3)")
    axes[0].set_xlabel("generation")
    axes[0].legend(fontsize=7)
    for ax, (field, title) in zip(axes[1:], _PANELS, strict=True):
        for i, (label, summaries) in enumerate(generations.items()):
            colour = f"C{i}"
            y = [getattr(s, field) for s in summaries]
            ax.plot(np.arange(1, len(y) + 1), y, marker="o", color=colour, label=label)
            if label in demonstrations:
                ax.axhline(getattr(demonstrations[label], field), color=colour, ls="--", lw=1)
            if online is not None and label in online:
                ax.axhline(getattr(online[label], field), color=colour, ls=":", lw=1)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("generation")
    for ax in axes:
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    axes[1].legend(fontsize=7, title="-- demos, .. online", title_fontsize=7)
    return fig
