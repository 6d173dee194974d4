"""Decision latency of the ITBN policy: pgmpy's variable elimination against the compiled fast path.

Trains a greeting model (on ``--data``, or on synthetic sessions from tests/greeting_segments.py),
replays the held-out sessions with oracle observations under each inference backend, and times
every policy step that asked the network something (a decision), and each query on its own.

    .venv/bin/python benchmarks/itbn_latency.py [--data DIR]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from learning.demonstrations import load_dataset
from learning.evaluate import make_observer, replay_session, select_episodes
from learning.policies.itbn.modeling_itbn import ItbnPolicy, ItbnReasoningModel
from learning.train import train_model


class CountingInference:
    """Wraps an inference engine, counting and recording the queries it answers."""

    def __init__(self, engine):
        self.engine = engine
        self.queries: list[tuple] = []

    def posterior(self, *query):
        self.queries.append(query)
        return self.engine.posterior(*query)


def decision_latencies(model: ItbnReasoningModel, episodes, backend: str,
                       passes: int = 2) -> tuple[list[np.ndarray], list[tuple]]:
    """Seconds taken by each policy step that queried the network, per pass over ``episodes``
    (the fast path compiles a table on the first query of each kind, so the first pass is cold)."""
    policy = ItbnPolicy(model, inference=backend, action_end="reported")
    counter = CountingInference(policy.inference)
    policy.inference = counter
    times: list[float] = []
    passes_times = []
    original_step = policy.step

    def timed_step(window):
        asked = len(counter.queries)
        began = time.perf_counter()
        action = original_step(window)
        if len(counter.queries) > asked:
            times.append(time.perf_counter() - began)
        return action

    policy.step = timed_step
    for _ in range(passes):
        times.clear()
        for episode in episodes:
            replay_session(policy, policy.fps, episode, make_observer("oracle", {}, np.random.default_rng(0)))
        passes_times.append(np.asarray(times))
    return passes_times, counter.queries


def query_latency(engine, queries: list[tuple], repeats: int) -> np.ndarray:
    """Seconds per query for each of ``queries`` (best of ``repeats``), after one warm-up call each."""
    for query in queries:
        engine.posterior(*query)
    best = []
    for query in queries:
        runs = []
        for _ in range(repeats):
            began = time.perf_counter()
            engine.posterior(*query)
            runs.append(time.perf_counter() - began)
        best.append(min(runs))
    return np.asarray(best)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=None, help="a greeting dataset (default: synthetic)")
    parser.add_argument("--sessions", type=int, default=12, help="held-out sessions to replay (default 12)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        data = args.data
        if data is None:
            sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
            from greeting_segments import write_greeting_dataset

            data = write_greeting_dataset(Path(tmp) / "data")
        model_dir = train_model("greeting", data, Path(tmp) / "model")
        model = ItbnReasoningModel.load(model_dir)
        episodes = select_episodes(model.training, load_dataset(data, "greeting").episodes, "test", data)[: args.sessions]

        rows, cold = {}, {}
        for backend in ("pgmpy", "fast"):
            (first, second), queries = decision_latencies(model, episodes, backend)
            rows[backend], cold[backend] = second, first
        engines = {"pgmpy": ItbnPolicy(model, "pgmpy").inference, "fast": ItbnPolicy(model, "fast").inference}
        distinct = list({repr(q): q for q in queries}.values())
        per_query = {name: query_latency(engine, distinct, repeats=5 if name == "pgmpy" else 200)
                     for name, engine in engines.items()}

    print(f"ITBN decision latency, {len(episodes)} held-out greeting sessions, "
          f"{len(rows['fast'])} decisions, {len(distinct)} distinct queries; second pass unless said "
          "(the fast path compiles a table on the first query of each kind)")
    print(f"{'':<28}{'pgmpy VE':>14}{'fast path':>14}{'ratio':>10}")
    for name, values in (("decision, median (ms)", {k: np.median(v) for k, v in rows.items()}),
                         ("decision, p99 (ms)", {k: np.percentile(v, 99) for k, v in rows.items()}),
                         ("first pass, p99 (ms)", {k: np.percentile(v, 99) for k, v in cold.items()}),
                         ("query, median (ms)", {k: np.median(v) for k, v in per_query.items()})):
        print(f"{name:<28}{1e3 * values['pgmpy']:>14.4f}{1e3 * values['fast']:>14.4f}"
              f"{values['pgmpy'] / values['fast']:>9.0f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
