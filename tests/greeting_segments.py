"""Synthetic greeting sessions written in the dataset format (labels only, no video), seeded.

The protocol is the study's: the robot's ``sd``; a compliant participant answers it, or the
prompt, after a latency; a valid response is rewarded after a short pause; no response within
the demonstrator's wait brings a ``prompt``, and after the last prompt an ``abort``. Timings follow
the simulator's demonstrator (waits 4-5.5 s, latencies 0.3-2.5 s after the robot's action ends).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from formats.dataset import DatasetHeader

LABELS = ["sd", "prompt", "reward", "abort", "response"]
ACTORS = {"sd": "robot", "prompt": "robot", "reward": "robot", "abort": "robot", "response": "human"}
FPS = 15


def _segment(label: str, start: float, end: float) -> dict:
    return {"label": label, "actor": ACTORS[label], "start_s": round(start, 6), "end_s": round(end, 6),
            "start_frame": int(np.ceil(start * FPS - 1e-9)), "end_frame": int(np.ceil(end * FPS - 1e-9))}


def greeting_session(rng: np.random.Generator, respond_to: int | None, max_prompts: int = 1) -> list[dict]:
    """One session's segments; ``respond_to`` is 0 (the sd), k (the k-th prompt) or None (never)."""
    t = rng.uniform(0.5, 1.5)
    segments = []
    for k in range(max_prompts + 1):
        label = "sd" if k == 0 else "prompt"
        end = t + rng.uniform(1.0, 3.0)
        segments.append(_segment(label, t, end))
        if respond_to == k:
            start = end + float(np.clip(rng.normal(1.0, 0.4), 0.3, 2.5))
            stop = start + rng.uniform(0.9, 2.6)
            segments.append(_segment("response", start, stop))
            reward = stop + rng.uniform(0.4, 1.2)
            segments.append(_segment("reward", reward, reward + rng.uniform(1.0, 3.0)))
            return segments
        t = end + rng.uniform(4.0, 5.5)
    segments.append(_segment("abort", t, t + rng.uniform(1.0, 3.0)))
    return segments


def write_greeting_dataset(root: Path, participants: int = 6, sessions: int = 18, compliant: int = 12,
                           seed: int = 0, max_prompts: int = 1) -> Path:
    """Write ``participants * sessions`` sessions (``compliant`` each answer) under ``root``."""
    rng = np.random.default_rng(seed)
    root = Path(root)
    index = 0
    for p in range(participants):
        for s in range(sessions):
            respond_to = int(rng.integers(0, max_prompts + 1)) if s < compliant else None
            segments = greeting_session(rng, respond_to, max_prompts)
            folder = root / "episodes" / f"{index:06d}"
            folder.mkdir(parents=True)
            (folder / "segments.json").write_text(json.dumps(segments))
            duration = segments[-1]["end_s"] + 0.8
            meta = {"seed": index, "success": True, "duration_s": duration, "frames": int(duration * FPS),
                    "participant": f"p{p:02d}", "compliant": respond_to is not None,
                    "response_modalities": ["gesture", "speech"] if respond_to is not None else [],
                    "prompts": sum(seg["label"] == "prompt" for seg in segments)}
            (folder / "meta.json").write_text(json.dumps(meta))
            index += 1
    header = DatasetHeader(task="greeting", labels=tuple(LABELS), actors=ACTORS, fps=FPS, width=640, height=480,
                           cameras=("head_camera",), render_preset="fast", seed=seed, episodes=index,
                           group_by="participant", may_repeat=("prompt",),
                           may_overlap=tuple(("response", a) for a in ("sd", "prompt", "reward", "abort")), extra={"generator": "tests.greeting_segments"})
    (root / "dataset.json").write_text(json.dumps(header.to_json()))
    return root
