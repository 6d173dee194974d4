"""The feature state of the MSS paper's policies: next-sub-task decisions as the paper learns them (section III-B): states from the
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
- *done* (ours): for each sub-task, how many times it is done (1 when it is done, for a task that
  does each once; a recipe's second sugar makes 2). In a demonstration these are the segments
  before the decision: the demonstrator's own choices, each of which happened. In the loop they are
  the policy's own choices that its completion check (:mod:`learning.policies.completion`) saw done.
  The two feature halves alone do not tell which sub-tasks are still to do once the effects look
  alike (a stirred cup is an unstirred one with a spoon laid back beside it); what the robot chose
  and saw happen does.

**Frame loss** (the paper's Table I): a fraction F of each segment's frames is removed before its
clip is sampled, half from its start and half from its end (the paper: 20% of 64 frames is 12).

**Accuracy**: correctly chosen next sub-tasks over sub-tasks executed (decisions), on the held-out
demonstrators' episodes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from formats.dataset import Episode
from learning.perception.modeling_itr import FeatureModel, clip_indices, read_frames


@dataclass
class Decisions:
    """Every decision of some episodes: the two feature halves over all B features, what is done, and the action."""

    recent: np.ndarray  # (n, B)
    history: np.ndarray  # (n, B)
    actions: np.ndarray  # (n,) index into the labels
    episodes: np.ndarray  # (n,) the episode's index
    done: np.ndarray | None = None  # (n, labels) of 0/1; None: a state of the two feature halves only
    recent_only: bool = False  # the paper's state alone (section III-C): the last clip's features

    def states(self, features: Sequence[int]) -> np.ndarray:
        features = list(features)
        if self.recent_only:
            return self.recent[:, features]
        parts = [self.recent[:, features], self.history[:, features]]
        return np.concatenate(parts + ([self.done] if self.done is not None else []), axis=1)

    def of(self, episodes: Sequence[int]) -> "Decisions":
        keep = np.isin(self.episodes, np.asarray(list(episodes)))
        return Decisions(self.recent[keep], self.history[keep], self.actions[keep], self.episodes[keep],
                         None if self.done is None else self.done[keep], self.recent_only)

    def paper_state(self) -> "Decisions":
        """The same decisions with the paper's state only (*recent*): what the features alone carry,
        without the history and *done* that tell what has been done."""
        return Decisions(self.recent, self.history, self.actions, self.episodes, self.done, True)

    def __len__(self) -> int:
        return len(self.actions)


def trimmed(start: int, end: int, frame_loss: float) -> tuple[int, int]:
    """``[start, end)`` less ``frame_loss`` of its frames, half from each end (at least one frame kept)."""
    if not 0 <= frame_loss < 1:
        raise ValueError(f"frame loss must be in [0, 1), got {frame_loss}")
    cut = int(round((end - start) * frame_loss / 2))
    start, end = start + cut, end - cut
    return (start, end) if end > start else (start, start + 1)


def segment_clips(model: FeatureModel, episode: Episode, n_frames: int,
                  frame_loss: float = 0.0) -> list[tuple[str, np.ndarray]]:
    """Each decision's (label chosen, frame indices of the clip it is decided on) in a video of
    ``n_frames``: for the first, the frames before the first segment; for the others, the segment
    just done, less ``frame_loss``."""
    count = model.config.clip_frames
    segments = sorted((s for s in episode.segments if s.label in model.labels), key=lambda s: s.start_frame)
    clips = []
    for j, segment in enumerate(segments):
        if j == 0:
            start, end = 0, max(1, min(segment.start_frame, n_frames))
        else:
            previous = segments[j - 1]
            start, end = trimmed(previous.start_frame, min(previous.end_frame, n_frames), frame_loss)
        clips.append((segment.label, clip_indices(start, end, count)))
    return clips


def episode_decisions(model: FeatureModel, episode: Episode, frame_loss: float = 0.0,
                      frames: np.ndarray | None = None, rows: np.ndarray | None = None) -> Decisions:
    """The decisions of one demonstration (see the module's docstring); ``rows``: the reduced map of
    every frame of the episode, when it is at hand."""
    if rows is None:
        frames = read_frames(episode, model.config.image_size) if frames is None else frames
        rows = model.reduced_map(frames, frames[0])
    clips = segment_clips(model, episode, len(rows), frame_loss)
    thresholds = np.maximum(model.thresholds, 1e-6)
    recent = np.array([rows[indices].max(axis=0) / thresholds for _, indices in clips]).reshape(
        len(clips), model.config.bottleneck)
    actions = np.array([model.labels.index(label) for label, _ in clips], dtype=np.int64)
    # Done before decision j: the segments before it, each of which the demonstrator did, counted
    # (a recipe's second sugar: 2; without repeats every entry is 0 or 1).
    done = np.zeros((len(clips), len(model.labels)))
    for j in range(1, len(clips)):
        done[j] = done[j - 1]
        done[j, actions[j - 1]] += 1.0
    history = np.maximum.accumulate(recent, axis=0) if len(recent) else recent
    return Decisions(recent, history, actions, np.full(len(actions), episode.index, dtype=np.int64), done)


def all_decisions(model: FeatureModel, episodes: Sequence[Episode], frame_loss: float = 0.0,
                  progress: bool = False, rows: dict[int, np.ndarray] | None = None) -> Decisions:
    """The decisions of ``episodes`` at ``frame_loss``. ``rows``, when given, holds each episode's
    reduced map by episode index, and is filled with those it lacks: a frame loss drops frames
    from the clips, not from the map, so one backbone pass over an episode serves every loss
    (the experiments' frame-loss table read each held-out video five times before)."""
    from tqdm import tqdm

    parts = []
    for episode in tqdm(episodes, desc=f"decisions (frame loss {frame_loss:.0%})", unit="episode",
                        disable=not progress):
        if rows is None:
            parts.append(episode_decisions(model, episode, frame_loss))
            continue
        if episode.index not in rows:
            frames = read_frames(episode, model.config.image_size)
            rows[episode.index] = model.reduced_map(frames, frames[0])
        parts.append(episode_decisions(model, episode, frame_loss, rows=rows[episode.index]))
    return concatenate_decisions(parts)


def concatenate_decisions(parts: Sequence[Decisions]) -> Decisions:
    return Decisions(*(np.concatenate([getattr(p, name) for p in parts])
                       for name in ("recent", "history", "actions", "episodes", "done")))


def accuracy(policy, decisions: Decisions, features: Sequence[int]) -> float:
    """Correctly chosen next sub-tasks over decisions."""
    if len(decisions) == 0:
        raise ValueError("no decisions to score")
    chosen = policy.probabilities(decisions.states(features)).argmax(axis=1)
    return float((chosen == decisions.actions).mean())


def demonstrated_precedence(episodes: Sequence[Episode], labels: Sequence[str]) -> np.ndarray:
    """``before[a, b]``: sub-task a's first instance came before sub-task b's first in every one of
    ``episodes`` (where a sub-task repeats, its later instances are :func:`allowed_choices`'s
    ``requires``)."""
    before = np.ones((len(labels), len(labels)), dtype=bool)
    np.fill_diagonal(before, False)
    for episode in episodes:
        order = [labels.index(s.label) for s in sorted(episode.segments, key=lambda s: s.start_frame)
                 if s.label in labels]
        rank: dict[int, int] = {}
        for k, label in enumerate(order):
            rank.setdefault(label, k)
        for a in range(len(labels)):
            for b in range(len(labels)):
                if a != b and not (a in rank and b in rank and rank[a] < rank[b]):
                    before[a, b] = False
    return before


def allowed_choices(decisions: Decisions, before: np.ndarray, labels: Sequence[str] = (),
                    repeats: Sequence[int] | None = None,
                    requires: dict[str, dict[str, dict[str, int]]] | None = None) -> np.ndarray:
    """``(n, actions)``: which sub-tasks each decision could take by the demonstrated partial order.

    A sub-task may be taken while fewer of it are done than the most one demonstration did
    (``repeats``, by label index; once each when None). Its first instance needs every sub-task
    that preceded it in every demonstration done (``before``) and, of the sub-tasks that repeat,
    as many as every demonstration had done by then (the recipe's last step waits for the second
    stir); a later instance (a recipe's second sugar) needs what every demonstration had done
    before it. ``requires`` gives those counts by label name and instance ("1", "2", ...:
    :func:`learning.policies.feature_policy.instance_requirements` with ``first=1``)."""
    n = len(before)
    most = np.ones(n, dtype=int) if repeats is None else np.asarray(repeats, dtype=int)
    index = {label: k for k, label in enumerate(labels)}
    later = {index[label]: {int(k): {index[a]: c for a, c in need.items() if a in index}
                            for k, need in instances.items()}
             for label, instances in (requires or {}).items() if label in index}
    allowed = np.zeros((len(decisions), n), dtype=bool)
    done = np.zeros(n, dtype=int)
    last_episode = None
    for k, (episode, action) in enumerate(zip(decisions.episodes, decisions.actions)):
        if episode != last_episode:
            done[:], last_episode = 0, episode
        for b in range(n):
            if done[b] >= most[b]:
                continue
            need = later.get(b, {}).get(int(done[b]) + 1, {})
            if done[b] == 0:
                allowed[k, b] = (all(done[a] > 0 for a in np.nonzero(before[:, b])[0])
                                 and all(done[a] >= c for a, c in need.items() if most[a] > 1))
            else:
                allowed[k, b] = all(done[a] >= c for a, c in need.items())
        done[int(action)] += 1
    return allowed
