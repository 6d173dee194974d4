"""The small end-to-end job behind ``make demo``: the whole pipeline on a small default.

For each registered task (:mod:`execution.tasks`): render the scene's cameras; generate a few
demonstrations; learn a policy that perceives from the rendered camera (the greeting: the ITBN-RM
with TR-LfD's window classifiers; tea: the MSS features and max-entropy policy) and roll it out in
closed loop, with a rerun recording of what it saw and decided and an MP4 of the rollouts; beside
it, the same task with the oracle observer, the yardstick of what the task allows. ``sees=False``
(``tlfd demo --quick``) runs the oracle only. Everything lands in ``out``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

from formats.atomic import write_text_atomic
from execution.tasks import runtimes
from sim.scenes import SCENES
from sim.stills import render_still


def run_demo(out: Path, seed: int = 0, rollouts: int = 2, workers: int = 2,
             report: Callable[[str], None] = print, sees: bool = True) -> dict:
    """Run the pipeline for every task; returns the figures it reports."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for name, info in SCENES.items():
        for camera in info.cameras:
            report(f"wrote {render_still(name, out / 'stills' / f'{name}_{camera}.png', camera=camera, seed=seed)}")
    figures = {name: runtime.demo(out, seed, workers, rollouts, report, sees=sees) for name, runtime in runtimes().items()}
    write_text_atomic(out / "summary.json", json.dumps(figures, indent=2) + "\n")
    recordings = [f["recording"] for f in figures.values() if "recording" in f]
    videos = [f["videos"] for f in figures.values() if "videos" in f]
    report(f"recordings: {', '.join(recordings)} (open with: rerun FILE)")
    report(f"videos: {', '.join(videos)}")
    for name, f in figures.items():
        seen = {k.removeprefix("rollout_pc_success_"): v for k, v in f.items() if k.startswith("rollout_pc_success_")}
        report(f"{name}: pc_success " + ", ".join(f"{v:.0f}% with the {k} observer" for k, v in seen.items()))
    return figures
