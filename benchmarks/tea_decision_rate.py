"""The tea loop that sees: decision latency (perception plus policy) and the loop's real-time factor at
10 fps, beside the oracle loop and the raw physics + render rate, all in the same run.

- *decision latency*: the wall time of each decision of a feature policy (the backbone over the
  decision's clip of 64 frames, the state, the policy), on one torch thread;
- *real-time factor*: simulated seconds per wall second of whole episodes run in this process (world,
  mink tracking, rendering at the model's size, perception, policy), with the learned policy and,
  from the same placements, with the ITBN-RM on the oracle observer;
- *raw*: the bare simulator stepping through each frame period and rendering one frame at the same
  size (:func:`loop_rate.raw_realtime_factor`), the limit both loops are measured against.

    python benchmarks/tea_decision_rate.py --model MAXENT_MODEL --oracle-model ITBN_MODEL [--episodes 2]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from loop_rate import raw_realtime_factor  # noqa: E402

from execution.rollout import rollout_seeds  # noqa: E402
from execution.runtime import ObserverSpec  # noqa: E402
from execution.tasks.tea import run_tea_episode  # noqa: E402
from formats.errors import ModelError  # noqa: E402
from learning.policies.factory import make_policy  # noqa: E402
from learning.policies.pretrained import VisualPolicy  # noqa: E402


def episodes_rate(policy, observer: str, seeds, size: int) -> tuple[float, float, int]:
    """(real-time factor, simulated s, successes) of one episode per seed, in this process."""
    simulated, successes, began = 0.0, 0, time.perf_counter()
    for index, seed in enumerate(seeds):
        record = run_tea_episode(policy, index, seed, ObserverSpec(observer), size, size)
        simulated += record["duration_s"]
        successes += record["success"]
    return simulated / (time.perf_counter() - began), simulated, successes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, required=True, help="a tea model of a visual policy (maxent, bc, gti)")
    parser.add_argument("--oracle-model", type=Path, required=True, help="a tea ITBN model, for the oracle loop")
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--seed", type=int, default=123)
    args = parser.parse_args()
    try:
        learned, oracle = make_policy(args.model), make_policy(args.oracle_model, action_end="reported")
    except ModelError as error:
        raise SystemExit(f"tea_decision_rate: {error}") from None
    if not isinstance(learned, VisualPolicy) or isinstance(oracle, VisualPolicy):
        raise SystemExit("tea_decision_rate: --model must be a visual policy and --oracle-model an ITBN")
    size = learned.model.config.image_size
    seeds = rollout_seeds(args.seed, args.episodes)
    raw, _ = raw_realtime_factor("tea", size, size, True)
    learned_rtf, learned_s, learned_ok = episodes_rate(learned, "learned", seeds, size)
    oracle_rtf, oracle_s, oracle_ok = episodes_rate(oracle, "oracle", seeds, size)
    latency = np.array(learned.latencies_s) * 1e3
    print(f"tea, {size}x{size} frames at 10 fps, {args.episodes} placements (seed {args.seed}), one process")
    print(f"decision latency ({learned.type}: perception + policy, one thread): {len(latency)} decisions, "
          f"mean {latency.mean():.0f} ms, p95 {np.percentile(latency, 95):.0f} ms, max {latency.max():.0f} ms")
    print(f"raw physics + render: {raw:.2f} simulated s per wall s")
    print(f"learned loop ({learned.type}): {learned_rtf:.2f} ({learned_rtf / raw:.2f} of raw), "
          f"{learned_s:.0f} simulated s, {learned_ok}/{args.episodes} successful")
    print(f"oracle loop (ITBN-RM): {oracle_rtf:.2f} ({oracle_rtf / raw:.2f} of raw), "
          f"{oracle_s:.0f} simulated s, {oracle_ok}/{args.episodes} successful")
    print(f"learned / oracle real-time factor: {learned_rtf / oracle_rtf:.2f}")


if __name__ == "__main__":
    main()
