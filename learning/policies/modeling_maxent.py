"""The tea's feature-constrained max-entropy policy in the closed loop: the camera in, a sub-task out.

The MSS paper's robot (section III-C) watches the table; when it is idle, the features of the most
recent frames, each reduced to its maximum, are the state of a stochastic policy over sub-tasks
(equation 6, fitted in :mod:`learning.maxent`). Here that is a :class:`VisualPolicy`: the loop
gives it nothing but :class:`CameraFrames`, and asks it for a sub-task while the robot is idle.

**The state at a decision** is the one :mod:`learning.tea_decisions` trains on, built from the
frames alone:

- *recent*: the backbone's reduced map of a clip of ``clip_frames`` frames sampled evenly from
  the frames seen since the policy's previous decision (for the first decision: every frame seen
  so far, the table as it stands), each feature reduced to its maximum over the clip and divided
  by its threshold. The frames since the last decision are those of the sub-task it chose, as a
  demonstration's segment is.
- *history*: the element-wise maximum of every recent half so far (what has been done, for
  varied orders);
- *seen*: for each sub-task, the most the R-GCN's probability of it (over the ITR graph of a
  decision's clip, every clip but the first) has reached so far: what the video has shown being done.
- The background of the backbone's input is the first frame the policy saw.

The policy picks the most probable sub-task (the policy's mode; ties: the first label). A frame
the camera lost is simply absent; with no frame since the last decision the policy waits (a
camera that loses every frame gets no decision, and the episode times out). A skill that failed
is seen, not reported: the policy chooses again from the frames of the attempt, and repeating the
sub-task is a valid choice.

**An attempt too short to be the sub-task.** The frames of a failed attempt look like the sub-task
begun (an arm reaching for the jug), and the R-GCN reads them as that sub-task: with no more than
the above, the policy takes a slipped grasp for milk added. So the policy also reasons about the
attempt's interval. ``model.json``'s ``durations_s`` holds each sub-task's shortest duration in
the training demonstrations. When the frames since the policy's last decision span less than
``attempt_share`` (0.9) of that duration for the sub-task it chose, the attempt is taken as not
done: its frames are set aside, the memory (*history*, *seen*) stays as it was before it, and the
policy decides again from the state it decided on last time. That state is unchanged, so it
chooses the same sub-task again: it retries. The span is measured on the camera's frame times from
the policy's own decision times; the loop asks for a decision only while the robot is idle (as it
always has), so the span is the attempt's, with up to a second of waiting. An attempt that fails
late, after most of its duration, is not caught this way. A model trained before ``durations_s``
existed takes every attempt as done.

On disk (``tlfd train tea --features [--policy maxent]``): ``config.json`` (``"type": "maxent"``,
:class:`~learning.policies.configuration_maxent.MaxEntConfig`), ``model.json`` (the terminal
sub-tasks, the training split) and ``features/`` (the backbone, thresholds, rankings and the fitted
lambdas in ``features/policies.json``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from formats.atomic import write_json_atomic
from formats.errors import ModelError, UserError
from formats.jsonfile import read_json_object
from learning.policies.configuration_maxent import FeaturePolicyConfig, MaxEntConfig
from learning.policies.pretrained import CameraFrames, Decision, PolicySnapshot, TrainingData, VisualPolicy

FORMAT = "tlfd-feature-policy"
VERSION = 1
PREVIEW_FRAMES = 8  # frames of a decision's clip shown in a recording


class _OneThread:
    """The backbone on one torch thread while the block runs: the loop runs one episode per process,
    and small convolutions on two threads beside a simulator only spin."""

    def __enter__(self):
        import torch

        self.before = torch.get_num_threads()
        torch.set_num_threads(1)

    def __exit__(self, *exc):
        import torch

        torch.set_num_threads(self.before)


def terminal_subtasks(episodes) -> list[str]:
    """The sub-tasks that end the demonstrations (the task is over once one of them is done)."""
    ends = set()
    for episode in episodes:
        segments = sorted(episode.segments, key=lambda s: s.start_frame)
        if segments:
            ends.add(segments[-1].label)
    return sorted(ends)


def shortest_durations(episodes) -> dict[str, float]:
    """Each sub-task's shortest labelled duration in the demonstrations, seconds."""
    shortest: dict[str, float] = {}
    for episode in episodes:
        for segment in episode.segments:
            duration = round(float(segment.end_s - segment.start_s), 6)
            shortest[segment.label] = min(shortest.get(segment.label, duration), duration)
    return dict(sorted(shortest.items()))


class TeaVisualPolicy(VisualPolicy):
    """What the tea's visual policies share: a ``config`` (windows, fps), a ``record`` (``training``,
    ``terminal``), ``labels``, and the last sub-task chosen."""

    record: dict[str, Any]
    labels: tuple[str, ...]
    _last_action: str | None

    # -- the Policy contract -------------------------------------------------------------------
    @property
    def task(self) -> str:
        return "tea"

    @property
    def training(self) -> dict[str, Any]:
        return self.record["training"]

    def demonstrated_repeats(self, label: str) -> int:
        return 1 if label in self.labels else 0

    @property
    def finished(self) -> bool:
        return self._last_action in self.record["terminal"]


class FeaturePolicy(TeaVisualPolicy):
    """A policy over the tea's video features (see the module docstring); subclasses choose the scorer."""

    type: ClassVar[str] = "maxent"
    config_class: ClassVar[type[FeaturePolicyConfig]] = MaxEntConfig
    scorer_name: ClassVar[str] = "maxent"  # which of policies.json's fits it uses

    def __init__(self, config: FeaturePolicyConfig, record: dict[str, Any], features_model, features: list[int],
                 scorer) -> None:
        super().__init__("observed")
        self.config, self.record = config, record
        self.model, self.features, self.scorer = features_model, features, scorer
        self.labels = tuple(features_model.labels)
        self.latencies_s: list[float] = []
        self.reset()

    def reset(self) -> None:
        self.decisions: list[Decision] = []
        self._pending: list[np.ndarray] = []  # frames seen since the last decision
        self._seen_until = -np.inf  # the time of the last frame seen (of the last pending one, when any)
        self._decided_at: float | None = None
        self._background: np.ndarray | None = None
        self._history: np.ndarray | None = None
        self._seen: np.ndarray | None = None
        self._last_action: str | None = None
        self._last: dict[str, Any] | None = None  # the last decision's state, for snapshots

    # -- seeing and deciding ---------------------------------------------------------------------
    def _see(self, frames: CameraFrames) -> None:
        size = self.model.config.image_size
        for t, frame in zip(frames.times, frames.frames):
            if t <= self._seen_until:  # a frame of an overlapping window, seen already
                continue
            if frame.shape[:2] != (size, size):
                import cv2

                frame = cv2.resize(frame, (size, size), interpolation=cv2.INTER_AREA)
            if self._background is None:
                self._background = frame
            self._pending.append(frame)
            self._seen_until = float(t)

    def state(self, clip: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(state, recent, history, seen) after a clip of frames; the policy's memory is not yet updated."""
        with _OneThread():
            recent, shown = self.model.clip_state(clip, self._background)
        if not self.decisions:  # the first clip is the table before anything was done: it shows no sub-task
            shown = np.zeros_like(shown)
        history = recent if self._history is None else np.maximum(self._history, recent)
        seen = shown if self._seen is None else np.maximum(self._seen, shown)
        return np.concatenate([recent[self.features], history[self.features], seen]), recent, history, seen

    def attempt_too_short(self) -> tuple[str, float, float] | None:
        """(sub-task, span s, shortest demonstrated s) when the frames since the last decision span
        less than ``attempt_share`` of the shortest demonstration of the sub-task then chosen."""
        if self._last_action is None or self._decided_at is None or not self._pending:
            return None
        shortest = self.record.get("durations_s", {}).get(self._last_action)
        span = self._seen_until - self._decided_at
        if shortest is None or span >= self.config.attempt_share * shortest:
            return None
        return self._last_action, span, float(shortest)

    def _decide(self, t: float) -> str | None:
        if not self._pending:
            return None  # nothing seen since the last decision: no new state to decide on
        from learning.perception.modeling_itr import clip_indices

        began = time.perf_counter()
        short = self.attempt_too_short()
        if short is not None:  # not done: decide again from the state before the attempt (see the module docstring)
            last = self._last
            choice = int(np.argmax(last["probabilities"]))
            label = self.labels[choice]
            self.latencies_s.append(time.perf_counter() - began)
            self._last = {**last, "t": t, "frames": len(self._pending), "short": short}
            self._pending, self._decided_at, self._last_action = [], t, label
            self.decisions.append(Decision(t, label, "action", float(last["probabilities"][choice])))
            return label
        pending = np.stack(self._pending)
        clip = pending[clip_indices(0, len(pending), self.model.config.clip_frames)]
        state, recent, history, seen = self.state(clip)
        probabilities = self.scorer.probabilities(state[None])[0]
        choice = int(np.argmax(probabilities))
        self.latencies_s.append(time.perf_counter() - began)
        label = self.labels[choice]
        preview = pending[clip_indices(0, len(pending), PREVIEW_FRAMES)]
        self._last = {"t": t, "probabilities": probabilities, "recent": recent, "history": history,
                      "seen": seen, "frames": len(pending), "preview": np.concatenate(list(preview), axis=1),
                      "short": None}
        self._history, self._seen, self._pending, self._last_action = history, seen, [], label
        self._decided_at = t
        self.decisions.append(Decision(t, label, "action", float(probabilities[choice])))
        return label

    def snapshot(self, t: float) -> PolicySnapshot:
        last = self._last
        if last is None:
            return PolicySnapshot(t, {}, {"frames_since_decision": float(len(self._pending))},
                                  f"**t = {t:.2f} s** · no decision yet ({len(self._pending)} frames seen)")
        candidates = {label: float(p) for label, p in zip(self.labels, last["probabilities"])}
        shown = self.features[:10]
        rows = "\n".join(f"| {f} | {last['recent'][f]:.2f} | {last['history'][f]:.2f} |" for f in shown)
        seen = ", ".join(f"{label} {p:.2f}" for label, p in zip(self.labels, last["seen"]))
        short = last["short"]
        retry = "" if short is None else (
            f"the attempt at {short[0]} was seen for {short[1]:.1f} s, less than {self.config.attempt_share:g} of "
            f"its shortest demonstration ({short[2]:.1f} s): taken as not done, decided again from the state "
            f"before it\n\n")
        text = (f"**last decision at {last['t']:.1f} s**: {self._last_action} "
                f"(p = {max(candidates.values()):.3f}) from a clip of {last['frames']} frames\n\n{retry}"
                f"seen done (the R-GCN's most probable over a clip so far): {seen}\n\n"
                f"{self.type} over the top {len(self.features)} {self.config.ranking} features; the first ten "
                f"(value / threshold):\n\n| feature | recent | history |\n|---|---|---|\n{rows}")
        return PolicySnapshot(t, candidates, {"frames_since_decision": float(len(self._pending))}, text,
                              {"clip": last["preview"]})

    # -- on disk ---------------------------------------------------------------------------------
    @classmethod
    def default_config(cls) -> FeaturePolicyConfig:
        return cls.config_class()

    @classmethod
    def load_config(cls, path: Path) -> FeaturePolicyConfig:
        return cls.config_class.load(path)

    @classmethod
    def from_pretrained(cls, model_dir: Path, **_: Any) -> "FeaturePolicy":
        from learning.perception.modeling_itr import FeatureModel
        from learning.tea_decisions import load_policies

        model_dir = Path(model_dir)
        try:
            config = cls.config_class.load(model_dir / "config.json")
        except ValueError as error:
            raise ModelError(f"{model_dir / 'config.json'}: {error}") from None
        path = model_dir / "model.json"
        record = read_json_object(path, ModelError, hint=f"train with `tlfd train tea --features --policy {cls.type}`")
        if record.get("format") != FORMAT or record.get("version") != VERSION:
            raise ModelError(f"{path}: not a {FORMAT} version {VERSION} file")
        if not (isinstance(record.get("terminal"), list) and record["terminal"]
                and isinstance(record.get("training"), dict)):
            raise ModelError(f"{path}: fields 'terminal' (sub-tasks) and 'training' (an object) are needed")
        durations = record.get("durations_s", {})
        if not (isinstance(durations, dict) and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0 for v in durations.values())):
            raise ModelError(f"{path}: 'durations_s' must map sub-tasks to positive seconds")
        features_model = FeatureModel.load(model_dir / "features")
        features, maxent, bc = load_policies(model_dir / "features", features_model.labels)
        if len(features) != min(config.top_features, features_model.config.bottleneck):
            raise ModelError(f"{model_dir / 'features' / 'policies.json'}: fitted on {len(features)} features, "
                             f"config.json asks for the top {config.top_features}")
        return cls(config, record, features_model, features, maxent if cls.scorer_name == "maxent" else bc)

    @classmethod
    def train(cls, data: TrainingData, out_dir: Path, config: FeaturePolicyConfig | None = None,
              report: Callable[[str], None] | None = None) -> Path:
        """Save the policy beside the features that ``tlfd train tea --features`` trained into
        ``out_dir/features`` (their ``policies.json`` holds the fitted max-entropy and BC policies)."""
        config = config or cls.default_config()
        out_dir = Path(out_dir)
        policies = out_dir / "features" / "policies.json"
        if data.dataset.task != "tea" or not policies.is_file():
            raise UserError(f"--policy {cls.type} chooses the tea's sub-tasks from its video features: "
                            "train with `tlfd train tea --features`")
        record = read_json_object(policies, ModelError)
        split = data.info.get("features", {}).get("split", {})
        train_ids = set(split.get("train_episodes", []))
        episodes = [e for e in data.dataset.episodes if e.index in train_ids and e.success]
        config.save(out_dir / "config.json")
        write_json_atomic(out_dir / "model.json", {
            "format": FORMAT, "version": VERSION, "policy": cls.type, "terminal": terminal_subtasks(episodes),
            "durations_s": shortest_durations(episodes),
            "features": record["features"], "ranking": record["ranking"],
            "training": {**data.info, "test_groups": split.get("test", []), "train_groups": split.get("train", [])}})
        if report is not None:
            report(f"{cls.type} policy: top {len(record['features'])} {record['ranking']} features; "
                   f"model in {out_dir}")
        return out_dir


class MaxEntFeaturePolicy(FeaturePolicy):
    """The feature-constrained max-entropy policy (equation 6)."""

    type = "maxent"
    config_class = MaxEntConfig
    scorer_name = "maxent"
