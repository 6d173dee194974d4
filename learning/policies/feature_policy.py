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
from learning.policies.completion import CompletionCheck, attempt_description, episode_examples, fit_completion
from learning.policies.feature_state import Decisions, accuracy, concatenate_decisions, episode_decisions
from learning.policies.maxent.configuration_maxent import FeaturePolicyConfig, MaxEntConfig
from learning.policies.maxent.fit import MaxEntPolicy, fit_maxent
from learning.policies.pretrained import CameraFrames, Decision, PolicySnapshot, TrainingData, VisualPolicy
from learning.threads import torch_threads

FORMAT = "tlfd-feature-policy"
VERSION = 1
PREVIEW_FRAMES = 8  # frames of a decision's clip shown in a recording


def terminal_subtasks(episodes) -> list[str]:
    """The sub-tasks that end the demonstrations (the task is over once one of them is done)."""
    ends = set()
    for episode in episodes:
        segments = sorted(episode.segments, key=lambda s: s.start_frame)
        if segments:
            ends.add(segments[-1].label)
    return sorted(ends)


def demonstrated_counts(episodes) -> dict[str, int]:
    """The most times each sub-task occurs in one demonstration (a tea recipe's repeats: 2 sugars)."""
    counts: dict[str, int] = {}
    for episode in episodes:
        seen: dict[str, int] = {}
        for segment in episode.segments:
            seen[segment.label] = seen.get(segment.label, 0) + 1
        for label, n in seen.items():
            counts[label] = max(counts.get(label, 0), n)
    return dict(sorted(counts.items()))


def instance_requirements(episodes, first: int = 2) -> dict[str, dict[str, dict[str, int]]]:
    """For each later instance of a repeated sub-task (its k-th, k >= ``first``, 2 unless the first
    instances are asked for too: a recipe's second sugar), the fewest times each other sub-task had
    been done when that instance began, over the demonstrations that have it:
    ``{"add_sugar": {"2": {"add_water": 1, "stir": 1, ...}}}``. What every
    demonstration had done first, as the held-out score's demonstrated partial order
    (:func:`learning.policies.feature_state.allowed_choices`), but for instances: a second spoonful
    looks like the first in the frames (the sugar dissolves), so which instance may come next is
    told by the counts alone."""
    needs: dict[str, dict[str, dict[str, int]]] = {}
    for episode in episodes:
        done: dict[str, int] = {}
        for segment in sorted(episode.segments, key=lambda s: (s.start_s, s.end_s)):
            k = done.get(segment.label, 0) + 1
            if k >= first:
                before = {label: n for label, n in done.items() if label != segment.label}
                prior = needs.setdefault(segment.label, {}).get(str(k))
                if prior is not None:
                    before = {label: min(n, prior[label]) for label, n in before.items() if label in prior}
                needs[segment.label][str(k)] = dict(sorted(before.items()))
            done[segment.label] = k
    return dict(sorted(needs.items()))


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
        if label not in self.labels:
            return 0
        return int(self.record.get("repeats", {}).get(label, 1))

    @property
    def repeats(self) -> np.ndarray:
        """How many times each label is done in a demonstration, at most (1 where none repeats)."""
        return np.array([self.demonstrated_repeats(label) or 1 for label in self.labels], dtype=float)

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

# The state's parts, in order: recent and history over the top features, done over the sub-tasks
# (the policy's own choices that its completion check saw done). Files of the states before it
# ("seen", "seen:rgcn": the R-GCN's readings) are refused.
STATE = ["recent", "history", "done:own-choices-seen"]


def _readings(model: FeatureModel, episodes: Sequence[Episode]) -> tuple[Decisions | None, dict]:
    """The decisions of ``episodes`` and their completion examples, each frame through the backbone once."""
    from learning.perception.modeling_itr import read_frames

    parts, examples = [], {}
    for episode in episodes:
        frames = read_frames(episode, model.config.image_size)
        rows = model.reduced_map(frames, frames[0])
        parts.append(episode_decisions(model, episode, rows=rows))
        for label, (done, undone) in episode_examples(episode, model.labels, rows, model.thresholds,
                                                      model.config.clip_frames).items():
            examples.setdefault(label, ([], []))[0].extend(done)
            examples[label][1].extend(undone)
    return (concatenate_decisions(parts) if parts else None), examples


def fit_and_save_policies(model: FeatureModel, episodes: Sequence[Episode], folder: Path, top: int = 30,
                          ranking: str = "temporal", l2: float = 1e-2, seed: int = 0,
                          report: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Fit the max-entropy policy and the BC baseline on the features' training demonstrators, over the
    top ``top`` features of ``ranking``; save them beside the features (``policies.json``, ``bc.pt``)."""
    import os

    import torch

    by_index = {e.index: e for e in episodes}
    train_ids = [i for i in model.record["split"]["train_episodes"] if i in by_index]
    test_ids = [i for i in model.record["split"].get("test_episodes", []) if i in by_index]
    decisions, examples = _readings(model, [by_index[i] for i in train_ids])
    completion = fit_completion(examples, model.labels, 2 * model.config.bottleneck, l2=l2)
    held_out = completion.scores(_readings(model, [by_index[i] for i in test_ids])[1]) if test_ids else None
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
              "completion": {**completion.to_dict(), "examples": {
                  label: {"done": len(done), "not_done": len(undone)} for label, (done, undone) in examples.items()},
                  "held_out": held_out},
              "train_accuracy": {"maxent": accuracy(maxent, decisions, features),
                                 "bc": accuracy(bc, decisions, features)}}
    write_json_atomic(folder / POLICIES_FILE, record)
    if report is not None:
        report(f"policies: max-entropy and BC fitted on {len(decisions)} decisions of {len(train_ids)} "
               f"demonstrations, top {len(features)} {ranking} features")
        if held_out:
            right = sum(v[kind][0] for v in held_out.values() for kind in v)
            total = sum(v[kind][1] for v in held_out.values() for kind in v)
            report(f"completion check: {right}/{total} held-out examples judged right (done and not done, "
                   f"{len(test_ids)} held-out demonstrations)")
    return record


def load_policies(folder: Path, labels: Sequence[str],
                  bottleneck: int) -> tuple[list[int], MaxEntPolicy, BcPolicy, CompletionCheck]:
    """The saved policies of a feature folder: (features, max-entropy, BC, the completion check)."""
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
    try:
        completion = CompletionCheck.from_dict(record["completion"], labels, 2 * bottleneck)
    except (KeyError, TypeError, ValueError) as error:
        raise ModelError(f"{path}: field 'completion' malformed ({error})") from None
    return features, MaxEntPolicy(weights, bias), BcPolicy(network), completion


class FeaturePolicy(SubtaskVisualPolicy):
    """A policy over the video features (see the module docstring); subclasses choose the scorer."""

    type: ClassVar[str] = "maxent"
    needs_features: ClassVar[bool] = True
    config_class: ClassVar[type[FeaturePolicyConfig]] = MaxEntConfig
    scorer_name: ClassVar[str] = "maxent"  # which of policies.json's fits it uses

    def __init__(self, config: FeaturePolicyConfig, record: dict[str, Any], features_model, features: list[int],
                 scorer, completion: CompletionCheck) -> None:
        super().__init__("observed")
        self.config, self.record = config, record
        self.model, self.features, self.scorer, self.completion = features_model, features, scorer, completion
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
        self._done = np.zeros(len(self.labels))  # its own choices that it saw done: how many times each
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

    def clip_rows(self, clip: np.ndarray) -> np.ndarray:
        """The backbone's reduced map ``(T, B)`` of a clip, the first frame seen as background."""
        with torch_threads(1):  # the backbone beside the simulator, one process an episode
            return self.model.reduced_map(clip, self._background)

    def state(self, rows: np.ndarray, done: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(state, recent, history) after a clip's reduced map ``rows``; the memory is not yet updated."""
        recent = rows.max(axis=0) / np.maximum(self.model.thresholds, 1e-6)
        history = recent if self._history is None else np.maximum(self._history, recent)
        return np.concatenate([recent[self.features], history[self.features], done]), recent, history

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

    def judge_attempt(self, rows: np.ndarray) -> dict[str, Any] | None:
        """Whether the sub-task chosen last got done, from the attempt's clip (``rows``): ``{"label",
        "done", "why"}``, or None before the first decision. ``attempt_check`` says how: ``seen`` (the
        completion check), ``timed`` (the ablation: long enough against the demonstrations' shortest)
        or ``none`` (every attempt done)."""
        label = self._last_action
        if label is None:
            return None
        if self.config.attempt_check == "seen":
            p = self.completion.probability(label, attempt_description(rows, self.model.thresholds))
            done = p >= self.config.completion_threshold
            return {"label": label, "done": done,
                    "why": f"the completion check gives it p = {p:.2f} of done "
                           f"(threshold {self.config.completion_threshold:g})"}
        if self.config.attempt_check == "timed":
            short = self.attempt_too_short()
            return {"label": label, "done": short is None,
                    "why": "it was seen for as long as its demonstrations" if short is None else
                    f"it was seen for {short[1]:.1f} s, less than {self.config.attempt_share:g} of its shortest "
                    f"demonstration ({short[2]:.1f} s)"}
        return {"label": label, "done": True, "why": "every attempt is taken as done (attempt_check none)"}

    def allowed(self, done: np.ndarray) -> np.ndarray:
        """Which sub-tasks it may choose, as the training demonstrations did them: a demonstrated one,
        each as many times as a demonstration did it (once, unless a recipe repeats it; not once more
        than it saw done), a repeat only once it saw done what every demonstration had done before
        that instance (model.json's ``instance_requires``), and a terminal one only once it saw every
        other demonstrated sub-task done that many times (none left: any demonstrated one)."""
        demonstrated = np.array([label in self.record["demonstrated"] for label in self.labels])
        terminal = np.array([label in self.record["terminal"] for label in self.labels])
        repeats = self.repeats
        allowed = demonstrated & (done < repeats)
        index = {label: k for k, label in enumerate(self.labels)}
        for label, instances in self.record.get("instance_requires", {}).items():
            need = instances.get(str(int(done[index[label]]) + 1)) if label in index else None
            if need and not all(other in index and done[index[other]] >= n for other, n in need.items()):
                allowed[index[label]] = False
        if not np.all(done[demonstrated & ~terminal] >= repeats[demonstrated & ~terminal]):
            allowed &= ~terminal
        return allowed if allowed.any() else demonstrated

    def _decide(self, t: float) -> str | None:
        if not self._pending:
            return None  # nothing seen since the last decision: no new state to decide on
        from learning.perception.modeling_itr import clip_indices

        began = time.perf_counter()
        pending = np.stack(self._pending)
        clip = pending[clip_indices(0, len(pending), self.model.config.clip_frames)]
        rows = self.clip_rows(clip)
        judged = self.judge_attempt(rows)
        preview = np.concatenate(list(pending[clip_indices(0, len(pending), PREVIEW_FRAMES)]), axis=1)
        if judged is not None and not judged["done"]:
            # Not done: the attempt leaves no trace in the memory, and the policy decides again from the
            # state it decided on last time: it chooses the same sub-task, and tries again.
            last = self._last
            probabilities = last["probabilities"]
            self._last = {**last, "t": t, "frames": len(pending), "preview": preview, "judged": judged}
        else:
            if judged is not None:
                self._done = self._done.copy()
                k = self.labels.index(judged["label"])
                self._done[k] = min(self._done[k] + 1.0, self.repeats[k])  # counted, up to the demonstrated
            state, recent, history = self.state(rows, self._done)
            probabilities = self.scorer.probabilities(state[None])[0]
            self._history = history
            self._last = {"t": t, "probabilities": probabilities, "recent": recent, "history": history,
                          "frames": len(pending), "preview": preview, "judged": judged}
        allowed = self.allowed(self._done)
        choice = int(np.argmax(np.where(allowed, probabilities, -np.inf)))
        self._last["allowed"] = allowed
        self.latencies_s.append(time.perf_counter() - began)
        label = self.labels[choice]
        self._pending, self._decided_at, self._last_action = [], t, label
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
        done = ", ".join(label if d == 1 else f"{label} x{d:g}" for label, d in zip(self.labels, self._done) if d) \
            or "nothing"
        held = ", ".join(label for label, a in zip(self.labels, last["allowed"]) if not a) or "none"
        judged = last["judged"]
        verdict = "" if judged is None else (
            f"the attempt at {judged['label']}: {judged['why']}: "
            f"{'done' if judged['done'] else 'taken as not done, decided again from the state before it'}\n\n")
        text = (f"**last decision at {last['t']:.1f} s**: {self._last_action} "
                f"(p = {candidates[self._last_action]:.3f}) from a clip of {last['frames']} frames\n\n{verdict}"
                f"done (its own choices it saw done): {done}; not to be chosen now: {held}\n\n"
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
        terminal, demonstrated = record.get("terminal"), record.get("demonstrated")
        if not (isinstance(terminal, list) and terminal and isinstance(demonstrated, list)
                and set(terminal) <= set(demonstrated) and isinstance(record.get("training"), dict)):
            raise ModelError(f"{path}: fields 'terminal' and 'demonstrated' (sub-tasks, the first among the second) "
                             f"and 'training' (an object) are needed; retrain with `tlfd train TASK --features`")
        repeats = record.get("repeats", {})
        if not (isinstance(repeats, dict) and all(isinstance(n, int) and not isinstance(n, bool) and n >= 1
                                                  for n in repeats.values())):
            raise ModelError(f"{path}: 'repeats' must map sub-tasks to how many times a demonstration did them (>= 1)")
        requires = record.get("instance_requires", {})
        if not (isinstance(requires, dict) and all(
                isinstance(instances, dict) and all(
                    isinstance(k, str) and k.isdigit() and isinstance(need, dict) and all(
                        isinstance(n, int) and not isinstance(n, bool) and n >= 1 for n in need.values())
                    for k, need in instances.items())
                for instances in requires.values())):
            raise ModelError(f"{path}: 'instance_requires' must map sub-tasks to instances ('2', ...) to the "
                             "times each other sub-task was done first (>= 1)")
        durations = record.get("durations_s", {})
        if not (isinstance(durations, dict) and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0 for v in durations.values())):
            raise ModelError(f"{path}: 'durations_s' must map sub-tasks to positive seconds")
        features_model = FeatureModel.load(model_dir / "features")
        features, maxent, bc, completion = load_policies(model_dir / "features", features_model.labels,
                                                         features_model.config.bottleneck)
        if len(features) != min(config.top_features, features_model.config.bottleneck):
            raise ModelError(f"{model_dir / 'features' / 'policies.json'}: fitted on {len(features)} features, "
                             f"config.json asks for the top {config.top_features}")
        return cls(config, record, features_model, features, maxent if cls.scorer_name == "maxent" else bc,
                   completion)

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
        counts = demonstrated_counts(episodes)
        write_json_atomic(out_dir / "model.json", {
            "format": FORMAT, "version": VERSION, "policy": cls.type, "task": data.dataset.task,
            "terminal": terminal_subtasks(episodes), "durations_s": shortest_durations(episodes),
            "demonstrated": [label for label in data.features.labels
                             if any(s.label == label for e in episodes for s in e.segments)],
            # A recipe's repeats (the most times a demonstration did each one), when any sub-task repeats.
            **({"repeats": counts, "instance_requires": instance_requirements(episodes)}
               if any(n > 1 for n in counts.values()) else {}),
            "features": fitted["features"], "ranking": fitted["ranking"],
            "training": {**data.info, "test_groups": split.get("test", []), "train_groups": split.get("train", [])}})
        if report is not None:
            report(f"{cls.type} policy: top {len(fitted['features'])} {fitted['ranking']} features; "
                   f"model in {out_dir}")
        return out_dir
