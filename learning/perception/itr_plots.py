"""Pictures of the tea features a person looks at (matplotlib, optional: the ``plot`` extra).

``activation_map.png`` is the paper's Fig. 2 for one demonstration: its reduced activation map
(features by frames), the events left after thresholding and the morphology, and the sub-task
boundaries. ``rankings.png`` shows the top of the temporal (R-GCN erasure) and the spatial
(linear model) rankings side by side.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from formats.atomic import write_bytes_atomic
from formats.dataset import Episode
from learning.perception.configuration_itr import ItrConfig
from learning.perception.itr_graph import extract_events


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    return plt


def _save(figure, path: Path) -> Path:
    import io

    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110)
    write_bytes_atomic(path, buffer.getvalue())
    return path


def draw_activation_map(path: Path, reduced: np.ndarray, thresholds: np.ndarray, config: ItrConfig,
                        episode: Episode, labels: Sequence[str]) -> Path | None:
    """Fig. 2 of one demonstration; None without matplotlib."""
    plt = _pyplot()
    if plt is None:
        return None
    events = extract_events(reduced, thresholds, config.closing, config.opening)
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(12, 6.5), sharex=True)
    top.imshow(reduced.T, aspect="auto", interpolation="nearest", cmap="viridis")
    top.set_ylabel("feature")
    top.set_title(f"episode {episode.index}: reduced activation map (max over height and width)")
    colours = plt.get_cmap("tab20")
    for k in range(len(events)):
        f = int(events.feature[k])
        bottom.broken_barh([(int(events.start[k]), int(events.end[k] - events.start[k]))], (f - 0.4, 0.8),
                           color=colours(f % 20))
    bottom.set_ylim(-0.5, config.bottleneck - 0.5)
    bottom.invert_yaxis()
    bottom.set_ylabel("feature")
    bottom.set_xlabel("frame")
    bottom.set_xlim(0, len(reduced))
    bottom.set_title(f"events: above the mean expression, closed ({config.closing}) then opened ({config.opening})", pad=14)
    for segment in episode.segments:
        if segment.label not in labels:
            continue
        for axis in (top, bottom):
            axis.axvline(segment.start_frame, color="white" if axis is top else "black", lw=0.8)
        bottom.text(segment.start_frame + 2, -0.9, segment.label, fontsize=7, va="bottom")
    figure.tight_layout()
    _save(figure, path)
    plt.close(figure)
    return path


def draw_rankings(path: Path, temporal: dict[str, Any], spatial: dict[str, Any], top: int = 30) -> Path | None:
    """Both rankings' top features by overall score; None without matplotlib."""
    plt = _pyplot()
    if plt is None:
        return None
    figure, axes = plt.subplots(1, 2, figsize=(12, 6))
    for axis, (name, rank) in zip(axes, (("temporal (R-GCN erasure)", temporal), ("spatial (linear model)", spatial))):
        order = rank["overall"][:top]
        scores = rank["overall_scores"][:top]
        shared = set(temporal["overall"][:top]) & set(spatial["overall"][:top])
        axis.barh(range(len(order)), scores, color=["tab:orange" if f in shared else "tab:blue" for f in order])
        axis.set_yticks(range(len(order)), [str(f) for f in order], fontsize=7)
        axis.invert_yaxis()
        axis.set_xlabel("sum over sub-tasks of the mean normalised logit drop")
        axis.set_title(f"{name}: top {len(order)} (orange: in both)")
    figure.tight_layout()
    _save(figure, path)
    plt.close(figure)
    return path
