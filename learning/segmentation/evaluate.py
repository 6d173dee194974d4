"""A segments folder scored against its dataset's own labels (``tlfd segment --score``).

Episodes whose labels the method read (few-shot's labelled ones, label-free's library episodes)
are not scored, nor are the robot's logged labels (copied, so exact by construction): what is scored
is what the method found. Intervals are 95% percentile bootstrap intervals over episodes (seeded).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from formats.dataset import read_dataset
from formats.atomic import write_json_atomic
from learning.segmentation.io import read_header, with_segments
from learning.segmentation.metrics import episode_streams, f1_from_counts, match_clusters, relabel, score
from learning.segmentation.segmenter import streams_to_find

BOOTSTRAP_SAMPLES = 1000


def _summary(pairs_by_episode: list[list[tuple[np.ndarray, np.ndarray]]], seed: int) -> dict[str, Any]:
    """Pooled scores, with bootstrap intervals from resampled episodes (each episode's counts are
    computed once: the scores are sums of them)."""
    parts = [score(pairs) for pairs in pairs_by_episode]
    taus = sorted(parts[0].counts)
    table = np.array([[p.correct_frames, p.frames, p.edit * p.videos, p.videos] +
                      [x for tau in taus for x in p.counts[tau]] for p in parts], dtype=np.float64)
    rng = np.random.default_rng(seed)
    samples = {key: [] for key in ("mof", "edit", *(f"f1@{round(t * 100)}" for t in taus))}
    for _ in range(BOOTSTRAP_SAMPLES):
        total = table[rng.integers(0, len(parts), len(parts))].sum(axis=0)
        samples["mof"].append(100.0 * total[0] / total[1])
        samples["edit"].append(total[2] / total[3])
        for k, tau in enumerate(taus):
            samples[f"f1@{round(tau * 100)}"].append(f1_from_counts(*total[4 + 3 * k:7 + 3 * k]))
    record = score(pair for pairs in pairs_by_episode for pair in pairs).to_json()
    record["interval95"] = {key: [float(np.percentile(v, 2.5)), float(np.percentile(v, 97.5))]
                            for key, v in samples.items()}
    record["episodes"] = len(pairs_by_episode)
    return record


def score_folder(task: str, data_dir: str | Path, segments_dir: str | Path, seed: int = 0,
                 write: bool = True) -> dict[str, Any]:
    """MoF, Edit and F1@{10,25,50} of a segments folder (pooled over the streams to find, and each
    stream alone), as named and after Hungarian matching of the predicted labels; saved as
    ``segments_dir/scores.json`` when ``write``."""
    dataset = read_dataset(data_dir, task)
    predicted = with_segments(dataset, segments_dir)
    header = read_header(Path(segments_dir))
    read = set(header.get("labelled_episodes", [])) | set(header.get("library", {}).values())
    scored = [(p, t) for p, t in zip(predicted.episodes, dataset.episodes) if t.index not in read]
    streams = streams_to_find(dataset)
    pairs = [episode_streams(p.segments, t.segments, int(t.meta["frames"]), streams) for p, t in scored]
    result: dict[str, Any] = {"method": header["method"], "labelled": header.get("labelled"),
                              "scored_episodes": [t.index for _, t in scored], "streams": [list(s) for s in streams]}
    result["named"] = _summary(pairs, seed)
    result["per_stream"] = {"+".join(s): _summary([[ep[k]] for ep in pairs], seed) for k, s in enumerate(streams)}
    matched = []
    for k in range(len(streams)):
        mapping = match_clusters([ep[k][0] for ep in pairs], [ep[k][1] for ep in pairs])
        matched.append([(relabel(ep[k][0], mapping), ep[k][1]) for ep in pairs])
    result["hungarian"] = _summary([[matched[k][i] for k in range(len(streams))] for i in range(len(pairs))], seed)
    if write:
        write_json_atomic(Path(segments_dir) / "scores.json", result)
    return result
