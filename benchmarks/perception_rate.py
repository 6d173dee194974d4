"""Learned perception's cost: per-window latency on one core, and the greeting loop with it beside the oracle.

    python benchmarks/perception_rate.py --model MODEL_DIR [--episodes 4] [--width 160] [--height 120]

MODEL_DIR is a greeting model trained with ``tlfd train greeting --perception srl``. Prints the
classifiers' latency per window (features and both networks, one thread) against the window's
own span (20 frames at 15 fps: 1.33 s of perception every 0.47 s), and the closed loop's real-time
factor with ``--observer learned`` beside the ``oracle`` loop with the same rendering, in one run.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np


def window_latency(model: Path, windows: int = 30) -> float:
    """Median seconds to classify one live window (20 rendered frames and their sound), one thread."""
    import torch

    from learning.perception.modeling_srl import SrlPerception
    from learning.perception.window import PerceptionWindow

    torch.set_num_threads(1)
    perception = SrlPerception.load(model / "perception")
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 255, (20, 120, 160, 3), dtype=np.uint8)
    audio = (0.05 * rng.standard_normal(int(20 / 15 * 16000))).astype(np.float32)
    window = PerceptionWindow(0.0, 20 / 15, np.arange(20) / 15, frames, audio, 16000)
    perception.classify(window)  # the first call pays the imports
    times = []
    for _ in range(windows):
        began = time.perf_counter()
        perception.classify(window)
        times.append(time.perf_counter() - began)
    return float(np.median(times))


def loop_realtime_factor(model: Path, observer: str, episodes: int, width: int, height: int) -> float:
    from execution.rollout import rollout

    with tempfile.TemporaryDirectory() as out:
        began = time.perf_counter()
        info = rollout("greeting", model, episodes, out, observer=observer, width=width, height=height,
                       progress=False, seed=99)
        elapsed = time.perf_counter() - began
    return sum(e["duration_s"] for e in info["per_episode"]) / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, required=True)
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--width", type=int, default=160)
    parser.add_argument("--height", type=int, default=120)
    args = parser.parse_args()
    latency = window_latency(args.model)
    stride_s = 7 / 15
    print(f"learned perception, one window (20 frames {args.width}x{args.height} + 1.33 s of sound), one thread:")
    print(f"  {1e3 * latency:.1f} ms median; a window comes every {1e3 * stride_s:.0f} ms: "
          f"{stride_s / latency:.1f}x real time")
    oracle = loop_realtime_factor(args.model, "oracle", args.episodes, args.width, args.height)
    learned = loop_realtime_factor(args.model, "learned", args.episodes, args.width, args.height)
    print(f"greeting loop, {args.episodes} episodes, rendering {args.width}x{args.height}, one worker:")
    print(f"  oracle observer:  {oracle:.2f} simulated s per wall s")
    print(f"  learned observer: {learned:.2f} simulated s per wall s ({100 * learned / oracle:.0f}% of the oracle loop)")


if __name__ == "__main__":
    main()
