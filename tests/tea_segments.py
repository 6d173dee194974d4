"""Tea datasets of labels only, written through the dataset contract, for tests that learn from
many demonstrations (the simulator takes about a minute for each)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from formats.dataset import DatasetHeader, Segment

TEA = ["turn_on_oven", "add_water", "add_teabag", "add_sugar", "add_milk", "stir", "turn_off_oven"]
FPS = 10


def write_tea_dataset(root: Path, episodes: int = 24, seed: int = 0, fps: int = FPS) -> Path:
    """Tea demonstrations: the oven, water, then teabag, sugar and milk in any order, stir, oven off."""
    rng = np.random.default_rng(seed)
    for i in range(episodes):
        order = TEA[:2] + list(rng.permutation(TEA[2:5])) + TEA[5:]
        t, segments = rng.uniform(0.3, 1.0), []
        for label in order:
            end = t + rng.uniform(2, 5)
            segments.append(Segment.from_times(label, "robot", t, end, fps).to_json())
            t = end + rng.uniform(0.2, 0.8)
        folder = root / "episodes" / f"{i:06d}"
        folder.mkdir(parents=True)
        (folder / "segments.json").write_text(json.dumps(segments))
        (folder / "meta.json").write_text(json.dumps({"seed": i, "success": True, "duration_s": t,
                                                      "frames": int(t * fps)}))
    header = DatasetHeader(task="tea", labels=tuple(TEA), actors={x: "robot" for x in TEA}, fps=fps, width=64,
                           height=64, cameras=("demo",), render_preset="fast", seed=seed, episodes=episodes)
    (root / "dataset.json").write_text(json.dumps(header.to_json()))
    return root
