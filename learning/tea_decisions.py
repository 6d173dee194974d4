"""The tea's next-sub-task decisions as the MSS paper learns them (section III-B): states from the
temporally grounded features of the video, the demonstrated next sub-task as the action.

**The state of decision j** (choosing the sub-task of segment j) has two halves, each over the
top-N features of a ranking, each feature's value over its threshold:

- *recent*: the features of the last clip, each reduced to its maximum (the paper's state, section
  III-C): the clip of ``clip_frames`` frames sampled evenly over the segment just done (for the
  first decision, over the frames before the first segment: the table as it stands);
- *history*: the element-wise maximum of the recent halves of every decision so far. The paper's
  demonstrations all follow one order, so the last clip tells what comes next; ours may vary
  (``--order varied``): after add_water, any of teabag, sugar and milk may follow, and only what
  has been done tells which are left. A feature that fired in any earlier sub-task stays high in
  the history, which carries that.
- *seen* (ours): for each sub-task, the most the R-GCN's probability of it has reached over the
  clips so far (each decision's clip after the first, classified from its ITR graph): what the video
  has shown being done. Added because the two feature halves did not tell that stir was still to do:
  after sugar, milk and teabag the max-entropy policy turned the oven off without stirring in 16 of
  100 closed-loop rollouts (seed 9001). A first version read the backbone's mean frame probabilities
  instead, and still skipped stir in 9 of 100 (seed 9002): a held-out add_sugar clip (the spoon over
  the cup) gave stir 0.3 to 0.5 there, where the R-GCN gives add_sugar at least 0.99.

**Frame loss** (the paper's Table I): a fraction F of each segment's frames is removed before its
clip is sampled, half from its start and half from its end (the paper: 20% of 64 frames is 12).

**Accuracy**: correctly chosen next sub-tasks over sub-tasks executed (decisions), on the held-out
demonstrators' episodes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from formats.atomic import write_json_atomic
from formats.dataset import Episode
from formats.errors import DatasetError, ModelError
from formats.jsonfile import read_json_object
from learning.maxent import MaxEntPolicy, fit_maxent
from learning.perception.modeling_itr import FeatureModel, clip_indices, read_frames


@dataclass
class Decisions:
    """Every decision of some episodes: the two state halves over all B features, and the action."""

    recent: np.ndarray  # (n, B)
    history: np.ndarray  # (n, B)
    actions: np.ndarray  # (n,) index into the labels
    episodes: np.ndarray  # (n,) the episode's index
    seen: np.ndarray | None = None  # (n, labels); None: a state of the two feature halves only
    recent_only: bool = False  # the paper's state alone (section III-C): the last clip's features

    def states(self, features: Sequence[int]) -> np.ndarray:
        features = list(features)
        if self.recent_only:
            return self.recent[:, features]
        parts = [self.recent[:, features], self.history[:, features]]
        return np.concatenate(parts + ([self.seen] if self.seen is not None else []), axis=1)

    def of(self, episodes: Sequence[int]) -> "Decisions":
        keep = np.isin(self.episodes, np.asarray(list(episodes)))
        return Decisions(self.recent[keep], self.history[keep], self.actions[keep], self.episodes[keep],
                         None if self.seen is None else self.seen[keep], self.recent_only)

    def paper_state(self) -> "Decisions":
        """The same decisions with the paper's state only (*recent*): what the features alone carry,
        without the history and *seen* that tell what has been done."""
        return Decisions(self.recent, self.history, self.actions, self.episodes, self.seen, True)

    def __len__(self) -> int:
        return len(self.actions)


def trimmed(start: int, end: int, frame_loss: float) -> tuple[int, int]:
    """``[start, end)`` less ``frame_loss`` of its frames, half from each end (at least one frame kept)."""
    if not 0 <= frame_loss < 1:
        raise ValueError(f"frame loss must be in [0, 1), got {frame_loss}")
    cut = int(round((end - start) * frame_loss / 2))
    start, end = start + cut, end - cut
    return (start, end) if end > start else (start, start + 1)


def episode_decisions(model: FeatureModel, episode: Episode, frame_loss: float = 0.0,
                      frames: np.ndarray | None = None) -> Decisions:
    """The decisions of one demonstration (see the module's docstring)."""
    config = model.config
    frames = read_frames(episode, config.image_size) if frames is None else frames
    segments = sorted((s for s in episode.segments if s.label in model.labels), key=lambda s: s.start_frame)
    recent, shown, actions = [], [], []
    for j, segment in enumerate(segments):
        if j == 0:
            start, end = 0, max(1, min(segment.start_frame, len(frames)))
        else:
            previous = segments[j - 1]
            start, end = trimmed(previous.start_frame, min(previous.end_frame, len(frames)), frame_loss)
        features, probabilities = model.clip_state(frames[clip_indices(start, end, config.clip_frames)], frames[0])
        recent.append(features)
        # The first decision's clip is the table before anything was done: it shows no sub-task.
        shown.append(probabilities if j else np.zeros_like(probabilities))
        actions.append(model.labels.index(segment.label))
    recent_array = np.array(recent).reshape(len(recent), config.bottleneck)
    shown_array = np.array(shown).reshape(len(shown), len(model.labels))
    history = np.maximum.accumulate(recent_array, axis=0) if len(recent) else recent_array
    seen = np.maximum.accumulate(shown_array, axis=0) if len(shown) else shown_array
    return Decisions(recent_array, history, np.array(actions, dtype=np.int64),
                     np.full(len(actions), episode.index, dtype=np.int64), seen)


def all_decisions(model: FeatureModel, episodes: Sequence[Episode], frame_loss: float = 0.0,
                  progress: bool = False) -> Decisions:
    from tqdm import tqdm

    parts = [episode_decisions(model, e, frame_loss)
             for e in tqdm(episodes, desc=f"decisions (frame loss {frame_loss:.0%})", unit="episode",
                           disable=not progress)]
    return Decisions(*(np.concatenate([getattr(p, name) for p in parts])
                       for name in ("recent", "history", "actions", "episodes", "seen")))


def fit_policy(kind: str, decisions: Decisions, features: Sequence[int], n_actions: int, l2: float = 1e-2,
               seed: int = 0):
    """A fitted policy over the states of ``features``: ``"maxent"`` or ``"bc"`` (the paper's baseline)."""
    states = decisions.states(features)
    if kind == "maxent":
        return fit_maxent(states, decisions.actions, n_actions, l2=l2)
    if kind == "bc":
        return fit_bc(states, decisions.actions, decisions.episodes, n_actions, seed)
    raise ValueError(f"unknown policy kind {kind!r}")


@dataclass(frozen=True)
class BcPolicy:
    """The paper's behaviour-cloning baseline: a small network on the same states."""

    network: object

    def probabilities(self, states: np.ndarray) -> np.ndarray:
        import torch

        with torch.no_grad():
            return torch.softmax(self.network(torch.from_numpy(np.atleast_2d(states).astype(np.float32))),
                                 dim=1).numpy()


BC_HIDDEN = 64


def _bc_network(inputs: int, n_actions: int):
    import torch

    return torch.nn.Sequential(torch.nn.Linear(inputs, BC_HIDDEN), torch.nn.ReLU(), torch.nn.Linear(BC_HIDDEN, n_actions))


def fit_bc(states: np.ndarray, actions: np.ndarray, episodes: np.ndarray, n_actions: int, seed: int = 0,
           patience: int = 20, max_epochs: int = 2000) -> BcPolicy:
    """Behaviour cloning as the paper ran it: 70% of the demonstrations to train on, 30% to validate,
    Adam, stopped when the validation loss has not fallen for ``patience`` epochs (the best weights kept)."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # a small network: more threads only spin against each other
    try:
        return _fit_bc(states, actions, episodes, n_actions, seed, patience, max_epochs)
    finally:
        torch.set_num_threads(threads)


def _fit_bc(states: np.ndarray, actions: np.ndarray, episodes: np.ndarray, n_actions: int, seed: int,
            patience: int, max_epochs: int) -> BcPolicy:
    import copy

    import torch

    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    demos = rng.permutation(np.unique(episodes))
    validation_count = max(1, int(round(0.3 * len(demos)))) if len(demos) > 1 else 0
    validation = np.isin(episodes, demos[:validation_count])
    train = ~validation
    network = _bc_network(states.shape[1], n_actions)
    optimiser = torch.optim.Adam(network.parameters(), lr=1e-3)
    x = torch.from_numpy(states.astype(np.float32))
    y = torch.from_numpy(actions)
    loss_fn = torch.nn.CrossEntropyLoss()
    best, best_state, waited = float("inf"), copy.deepcopy(network.state_dict()), 0
    for _ in range(max_epochs):
        network.train()
        loss = loss_fn(network(x[train]), y[train])
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        if not validation.any():
            continue
        network.eval()
        with torch.no_grad():
            valid = float(loss_fn(network(x[validation]), y[validation]))
        if valid < best - 1e-6:
            best, best_state, waited = valid, copy.deepcopy(network.state_dict()), 0
        else:
            waited += 1
            if waited >= patience:
                break
    network.load_state_dict(best_state)
    network.eval()
    return BcPolicy(network)


def accuracy(policy: MaxEntPolicy | BcPolicy, decisions: Decisions, features: Sequence[int]) -> float:
    """Correctly chosen next sub-tasks over decisions."""
    if len(decisions) == 0:
        raise ValueError("no decisions to score")
    chosen = policy.probabilities(decisions.states(features)).argmax(axis=1)
    return float((chosen == decisions.actions).mean())


# --------------------------------------------------------------------- the fitted policies on disk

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
    network = _bc_network(dims, len(labels))
    try:
        network.load_state_dict(torch.load(folder / "bc.pt", weights_only=True))
    except (FileNotFoundError, RuntimeError, OSError, EOFError) as error:
        raise ModelError(f"{folder / 'bc.pt'}: {str(error).splitlines()[0]}") from None
    network.eval()
    return features, MaxEntPolicy(weights, bias), BcPolicy(network)


def demonstrated_precedence(episodes: Sequence[Episode], labels: Sequence[str]) -> np.ndarray:
    """``before[a, b]``: sub-task a came before sub-task b in every one of ``episodes``."""
    before = np.ones((len(labels), len(labels)), dtype=bool)
    np.fill_diagonal(before, False)
    for episode in episodes:
        order = [labels.index(s.label) for s in sorted(episode.segments, key=lambda s: s.start_frame)
                 if s.label in labels]
        rank = {label: k for k, label in enumerate(order)}
        for a in range(len(labels)):
            for b in range(len(labels)):
                if a != b and not (a in rank and b in rank and rank[a] < rank[b]):
                    before[a, b] = False
    return before


def allowed_choices(decisions: Decisions, before: np.ndarray) -> np.ndarray:
    """``(n, actions)``: which sub-tasks each decision could take by the demonstrated partial order:
    not done yet, and every sub-task that preceded it in every demonstration done."""
    allowed = np.zeros((len(decisions), len(before)), dtype=bool)
    done: set[int] = set()
    last_episode = None
    for k, (episode, action) in enumerate(zip(decisions.episodes, decisions.actions)):
        if episode != last_episode:
            done, last_episode = set(), episode
        for b in range(len(before)):
            allowed[k, b] = b not in done and all(a in done for a in np.nonzero(before[:, b])[0])
        done.add(int(action))
    return allowed


def evaluate_policies(model_dir: Path, episodes: Sequence[Episode], frame_loss: float = 0.0) -> dict[str, Any]:
    """The saved policies' accuracy on the held-out demonstrators' decisions, with ``frame_loss``;
    beside it, how often the choice was one the training demonstrations' partial order allows
    (with varied orders the next sub-task is the demonstrator's habit, not the task's rule)."""
    folder = Path(model_dir) / "features"
    model = FeatureModel.load(folder)
    features, maxent, bc = load_policies(folder, model.labels)
    by_index = {e.index: e for e in episodes}
    test_ids = [i for i in model.record["split"]["test_episodes"] if i in by_index]
    if not test_ids:
        raise DatasetError("the dataset holds none of the model's held-out demonstrations "
                           f"({', '.join(model.record['split']['test'])}); evaluate on the dataset it was trained on")
    decisions = all_decisions(model, [by_index[i] for i in test_ids], frame_loss, progress=True)
    chosen = {name: policy.probabilities(decisions.states(features)).argmax(axis=1)
              for name, policy in (("maxent", maxent), ("bc", bc))}
    train_ids = set(model.record["split"]["train_episodes"])
    before = demonstrated_precedence([e for e in episodes if e.index in train_ids], model.labels)
    allowed = allowed_choices(decisions, before)
    rows = np.arange(len(decisions))
    if (Path(model_dir) / "gti.pt").is_file():  # a GTI-like baseline's model: its choices on the same decisions
        from learning.policies.modeling_gti import GtiPolicy, gti_choices

        gti = GtiPolicy.from_pretrained(Path(model_dir))
        chosen["gti"] = gti_choices(gti.model, [by_index[i] for i in test_ids], frame_loss)
    return {
        "frame_loss": frame_loss, "test_demonstrators": model.record["split"]["test"],
        "test_episodes": test_ids, "decisions": len(decisions), "features": features,
        "accuracy": {name: float((c == decisions.actions).mean()) for name, c in chosen.items()},
        "allowed": {name: float(allowed[rows, c].mean()) for name, c in chosen.items()},
        "chance": 1.0 / len(model.labels),
    }
