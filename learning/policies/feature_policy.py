"""What the feature policies share (max-entropy and BC): the closed loop over the video's features,
their fitting from the demonstrations' decisions, and their files.

A feature policy watches the camera only (:class:`~learning.policies.pretrained.CameraFrames`) and
is asked for a sub-task while the robot is idle. Its state is :mod:`learning.policies.feature_state`'s,
built from the frames it has seen; its scorer is the max-entropy model
(:mod:`learning.policies.maxent.fit`) or the BC network (:mod:`learning.policies.bc.network`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from formats.atomic import write_json_atomic
from formats.dataset import Episode
from formats.errors import ModelError, UserError
from formats.jsonfile import read_json_object
from learning.perception.modeling_itr import FeatureModel
from learning.policies.bc.network import BC_HIDDEN, BcPolicy, bc_network, fit_bc
from learning.policies.feature_state import Decisions, accuracy, all_decisions
from learning.policies.maxent.configuration_maxent import FeaturePolicyConfig, MaxEntConfig
from learning.policies.maxent.fit import MaxEntPolicy, fit_maxent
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


class SubtaskVisualPolicy(VisualPolicy):
    """What the visual policies over a task's sub-tasks share: a ``config`` (windows, fps), a ``record``
    (``training``, ``terminal``, ``task``), ``labels``, and the last sub-task chosen."""

    record: dict[str, Any]
    labels: tuple[str, ...]
    _last_action: str | None

    # -- the Policy contract -------------------------------------------------------------------
    @property
    def task(self) -> str:
        return self.record.get("task", "tea")  # models saved before model.json named its task were tea's

    @property
    def training(self) -> dict[str, Any]:
        return self.record["training"]

    @property
    def frame_size(self) -> tuple[int, int]:
        return (self.model.config.image_size,) * 2

    def demonstrated_repeats(self, label: str) -> int:
        return 1 if label in self.labels else 0

    @property
    def finished(self) -> bool:
        return self._last_action in self.record["terminal"]


def fit_policy(kind: str, decisions: Decisions, features: Sequence[int], n_actions: int, l2: float = 1e-2,
               seed: int = 0):
    """A fitted policy over the states of ``features``: ``"maxent"`` or ``"bc"`` (the paper's baseline)."""
    states = decisions.states(features)
    if kind == "maxent":
        return fit_maxent(states, decisions.actions, n_actions, l2=l2)
    if kind == "bc":
        return fit_bc(states, decisions.actions, decisions.episodes, n_actions, seed)
    raise ValueError(f"unknown policy kind {kind!r}")


POLICIES_FILE = "policies.json"

# The state's parts, in order: recent and history over the top features, seen over the sub-tasks
# (from the R-GCN; "seen" alone marks a file whose seen came from the backbone, refused).
STATE = ["recent", "history", "seen:rgcn"]


def fit_and_save_policies(model: FeatureModel, episodes: Sequence[Episode], folder: Path, top: int = 30,
                          ranking: str = "temporal", l2: float = 1e-2, seed: int = 0,
                          report: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Fit the max-entropy policy and the BC baseline on the features' training demonstrators, over the
    top ``top`` features of ``ranking``; save them beside the features (``policies.json``, ``bc.pt``)."""
    import os

    import torch

    by_index = {e.index: e for e in episodes}
    train_ids = [i for i in model.record["split"]["train_episodes"] if i in by_index]
    decisions = all_decisions(model, [by_index[i] for i in train_ids])
    features = model.record["rankings"][ranking]["overall"][:min(top, model.config.bottleneck)]
    maxent = fit_policy("maxent", decisions, features, len(model.labels), l2=l2)
    bc = fit_policy("bc", decisions, features, len(model.labels), seed=seed)
    tmp = folder / f".bc.pt.tmp-{os.getpid()}"
    torch.save(bc.network.state_dict(), tmp)
    os.replace(tmp, folder / "bc.pt")
    record = {"features": [int(f) for f in features], "ranking": ranking, "l2": l2, "seed": seed,
              "state": STATE,
              "training_decisions": len(decisions),
              "maxent": {"weights": maxent.weights.tolist(), "bias": maxent.bias.tolist()},
              "bc": {"hidden": BC_HIDDEN, "weights": "bc.pt"},
              "train_accuracy": {"maxent": accuracy(maxent, decisions, features),
                                 "bc": accuracy(bc, decisions, features)}}
    write_json_atomic(folder / POLICIES_FILE, record)
    if report is not None:
        report(f"policies: max-entropy and BC fitted on {len(decisions)} decisions of {len(train_ids)} "
               f"demonstrations, top {len(features)} {ranking} features")
    return record


def load_policies(folder: Path, labels: Sequence[str]) -> tuple[list[int], MaxEntPolicy, BcPolicy]:
    """The saved policies of a feature folder: (features, max-entropy, BC)."""
    import torch

    path = folder / POLICIES_FILE
    record = read_json_object(path, ModelError, hint="train with `tlfd train tea --features`")
    try:
        features = [int(f) for f in record["features"]]
        weights = np.array(record["maxent"]["weights"], dtype=np.float64)
        bias = np.array(record["maxent"]["bias"], dtype=np.float64)
    except (KeyError, TypeError, ValueError) as error:
        raise ModelError(f"{path}: malformed ({error})") from None
    if record.get("state") != STATE:
        raise ModelError(f"{path}: fitted on another state ({record.get('state', ['recent', 'history'])}); "
                         f"retrain with `tlfd train tea --features`")
    dims = 2 * len(features) + len(labels)
    if weights.shape != (len(labels), dims) or bias.shape != (len(labels),):
        raise ModelError(f"{path}: the max-entropy lambdas must be {len(labels)} x {dims}")
    network = bc_network(dims, len(labels))
    try:
        network.load_state_dict(torch.load(folder / "bc.pt", weights_only=True))
    except (FileNotFoundError, RuntimeError, OSError, EOFError) as error:
        raise ModelError(f"{folder / 'bc.pt'}: {str(error).splitlines()[0]}") from None
    network.eval()
    return features, MaxEntPolicy(weights, bias), BcPolicy(network)


class FeaturePolicy(SubtaskVisualPolicy):
    """A policy over the video features (see the module docstring); subclasses choose the scorer."""

    type: ClassVar[str] = "maxent"
    needs_features: ClassVar[bool] = True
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
        model_dir = Path(model_dir)
        try:
            config = cls.config_class.load(model_dir / "config.json")
        except ValueError as error:
            raise ModelError(f"{model_dir / 'config.json'}: {error}") from None
        path = model_dir / "model.json"
        record = read_json_object(path, ModelError, hint=f"train with `tlfd train TASK --features --policy {cls.type}`")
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
        """Fit the policy on ``data.features`` (the video feature model trained with it): the max-entropy
        policy and the BC baseline over the top features, saved in ``out_dir/features/policies.json``
        beside the features, and the policy's own ``model.json``."""
        config = config or cls.default_config()
        out_dir = Path(out_dir)
        if data.features is None:
            raise UserError(f"the {cls.type} policy chooses from the video features: train them with it "
                            "(features=True)")
        fitted = fit_and_save_policies(data.features, data.dataset.episodes, out_dir / "features",
                                       top=config.top_features, ranking=config.ranking, report=report)
        split = data.info.get("features", {}).get("split", {})
        train_ids = set(split.get("train_episodes", []))
        episodes = [e for e in data.dataset.episodes if e.index in train_ids and e.success]
        config.save(out_dir / "config.json")
        write_json_atomic(out_dir / "model.json", {
            "format": FORMAT, "version": VERSION, "policy": cls.type, "task": data.dataset.task,
            "terminal": terminal_subtasks(episodes), "durations_s": shortest_durations(episodes),
            "features": fitted["features"], "ranking": fitted["ranking"],
            "training": {**data.info, "test_groups": split.get("test", []), "train_groups": split.get("train", [])}})
        if report is not None:
            report(f"{cls.type} policy: top {len(fitted['features'])} {fitted['ranking']} features; "
                   f"model in {out_dir}")
        return out_dir
