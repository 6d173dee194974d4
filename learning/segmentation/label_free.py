"""Label-free segmentation: no episode's labels are read; boundaries come from the video and sound.

- **Logged labels** (the robot's own actions, where it keeps a log:
  :func:`learning.segmentation.segmenter.logged_labels`) are copied from the log.
- **A person's labels** (the greeting's ``response``): the person's activity is the larger of two
  robust z-scores, of the frame's motion and of the sound's energy, each against the episode's own
  frames outside the robot's logged actions (median and MAD); the robot's own motion and voice hide
  the person's, so frames inside its actions are not searched. Frames whose activity, averaged over
  ``smooth_s``, passes ``threshold`` make runs; runs closer than ``gap_s`` are joined and runs shorter
  than ``min_s`` dropped.
- **The robot's demonstrated skills** (tea): the arm leaves its rest pose for each skill and comes
  back, so a frame is active when its distance to the episode's first frame stands ``rest_margin``
  above the rest level around it: the larger of the smallest distance in the ``rest_window_s``
  before it and the one after it (the scene changes as the task goes, so the rest level rises).
  Runs as above.
- **Names**: a stream of one label names each run that label. Otherwise each run takes the name of
  the skill it looks most like in the **skill library**: one exemplar clip per label (the frames of
  one segment of that label, from one episode, :attr:`LabelFreeSegmenter.library`), as if the robot
  had filmed each of its skills once. The library gives, per skill, only the clip's mean motion map
  (where the motion is) and its change from first to last frame (what the skill does to the scene);
  not its time, length or place in any order. Runs and skills are matched one to one by the
  Hungarian algorithm (each skill once, as the dataset's ``may_repeat`` says), on the summed cosine
  distances; runs left over are dropped.

Library episodes are not scored (their exemplar clips are labels).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import maximum_filter1d, minimum_filter1d
from scipy.optimize import linear_sum_assignment

from formats.dataset import Dataset, Episode, Segment
from formats.errors import DatasetError
from learning.segmentation.features import FrameFeatures, smooth
from learning.segmentation.metrics import BACKGROUND, frame_labels
from learning.segmentation.segmenter import (FeaturesOf, Segmenter, Setting, log_of, logged_labels,
                                             streams_to_find, to_segments)


@dataclass(frozen=True)
class LabelFreeConfig:
    """The label-free method's settings (chosen on the development seeds, docs/segmentation.md)."""

    threshold: float = 6.0  # a person's activity: robust z-score
    smooth_s: float = 0.4
    gap_s: float = 0.6  # runs closer than this are one
    min_s: float = 0.5  # runs shorter than this are dropped
    rest_window_s: float = 15.0  # the demonstrated skills' rest level: the smallest distance within it
    rest_margin: float = 0.004  # ... and a frame is active this far above it (grid colour units, [0, 1])
    skill_min_s: float = 3.0
    skill_gap_s: float = 0.5


def robust_z(values: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """``values`` as z-scores against the median and MAD of ``values[reference]``."""
    base = values[reference] if reference.any() else values
    median = float(np.median(base))
    spread = 1.4826 * float(np.median(np.abs(base - median))) + 1e-6
    return (values - median) / spread


def join_runs(active: np.ndarray, gap: int, minimum: int) -> np.ndarray:
    """``active`` with gaps shorter than ``gap`` frames filled and runs shorter than ``minimum`` cleared."""
    active = active.copy()
    if gap > 1:
        active = minimum_filter1d(maximum_filter1d(active.astype(np.uint8), gap), gap).astype(bool) | active
    padded = np.r_[False, active, False]
    starts, ends = np.flatnonzero(padded[1:] & ~padded[:-1]), np.flatnonzero(~padded[1:] & padded[:-1])
    for start, end in zip(starts, ends):
        if end - start < minimum:
            active[start:end] = False
    return active


def intervals(active: np.ndarray) -> list[tuple[int, int]]:
    padded = np.r_[False, active, False]
    return list(zip(np.flatnonzero(padded[1:] & ~padded[:-1]), np.flatnonzero(~padded[1:] & padded[:-1])))


def descriptor(features: FrameFeatures, start: int, end: int) -> tuple[np.ndarray, np.ndarray]:
    """What a clip looks like: its mean motion map and its change from first to last frame."""
    return features.motion[start:end].mean(axis=0), features.appearance[end - 1] - features.appearance[start]


def cosine_distance(a: np.ndarray, b: np.ndarray) -> float:
    return 1.0 - float(a @ b) / (float(np.linalg.norm(a) * np.linalg.norm(b)) + 1e-12)


def person_activity(features: FrameFeatures, acting: np.ndarray, fps: float, config: LabelFreeConfig) -> np.ndarray:
    """How active the person is in each frame: the larger robust z-score of motion and sound energy
    against the frames outside the robot's actions; inside them, minus infinity (not searched)."""
    width = max(1, int(round(config.smooth_s * fps)))
    quiet = ~acting
    activity = robust_z(smooth(features.motion_energy(), width), quiet)
    if features.sound is not None:
        activity = np.maximum(activity, robust_z(smooth(features.sound, width), quiet))
    return np.where(quiet, activity, -np.inf)


def person_sequence(activity: np.ndarray, fps: float, config: LabelFreeConfig) -> np.ndarray:
    """A person's one label (0) where the activity passes the threshold, as one run: the most active
    of the runs (joined across short gaps, short ones dropped), since the label may not repeat."""
    active = join_runs(activity > config.threshold, int(round(config.gap_s * fps)), int(round(config.min_s * fps)))
    sequence = np.full(len(activity), BACKGROUND, dtype=np.int64)
    found = intervals(active)
    if found:
        start, end = max(found, key=lambda r: float(np.clip(activity[r[0]:r[1]], 0, None).sum()))
        sequence[start:end] = 0
    return sequence


class LabelFreeSegmenter(Segmenter):
    """Segments from the video and sound, named from the robot's log and its skill library."""

    name = "label-free"

    def __init__(self, config: LabelFreeConfig | None = None):
        self.config = config or LabelFreeConfig()
        self.library: dict[str, tuple[int, tuple[np.ndarray, np.ndarray]]] = {}

    def fit(self, setting: Setting, features_of: FeaturesOf) -> None:
        """Film the skill library: for each label of a stream of several, one clip from the first of
        the ``setting.labelled`` episodes (the library episodes, in their order) that performs it."""
        self.dataset = setting.dataset
        if any(len(s) > 1 and self.dataset.actors[s[0]] == "human" for s in streams_to_find(self.dataset)):
            raise DatasetError(f"{self.dataset.root}: label-free segmentation finds one person's label per stream")
        wanted = [label for stream in streams_to_find(self.dataset) if len(stream) > 1 for label in stream]
        by_index = {e.index: e for e in self.dataset.episodes}
        self.library = {}
        for label in wanted:  # a skill no library episode performs stays out of the library
            for index in setting.labelled:
                clip = next((s for s in by_index[index].segments if s.label == label), None)
                if clip is not None:
                    self.library[label] = (index, descriptor(features_of(by_index[index]), clip.start_frame,
                                                             clip.end_frame))
                    break

    def library_episodes(self) -> dict[str, int]:
        """Which episode each skill's exemplar clip comes from."""
        return {label: index for label, (index, _) in self.library.items()}

    def segment(self, episode: Episode, features: FrameFeatures | None) -> list[Segment]:
        assert features is not None
        dataset: Dataset = self.dataset
        fps, config = dataset.fps, self.config
        log = log_of(episode, dataset)
        acting = frame_labels(log, list(logged_labels(dataset)), features.frames) != BACKGROUND
        found = list(log)
        for stream in streams_to_find(dataset):
            if dataset.actors[stream[0]] == "human":
                sequence = person_sequence(person_activity(features, acting, fps, config), fps, config)
            else:
                active = join_runs(self._skill_active(features), int(round(config.skill_gap_s * fps)),
                                   int(round(config.skill_min_s * fps)))
                sequence = self._name(features, intervals(active), stream)
            found += to_segments(sequence, stream, dataset, episode)
        return sorted(found, key=lambda s: (s.start_s, s.end_s))

    def _skill_active(self, features: FrameFeatures) -> np.ndarray:
        distance = smooth(np.abs(features.appearance - features.appearance[:1]).mean(axis=1), 3)
        window = max(1, int(round(self.config.rest_window_s * self.dataset.fps)))
        before = minimum_filter1d(distance, window + 1, origin=window // 2)  # the smallest in [t - window, t]
        after = minimum_filter1d(distance, window + 1, origin=-((window + 1) // 2))  # ... in [t, t + window]
        return distance > np.maximum(before, after) + self.config.rest_margin

    def _name(self, features: FrameFeatures, found: list[tuple[int, int]], stream: tuple[str, ...]) -> np.ndarray:
        """Frame-wise labels of a stream of skills for the runs ``found``: each run named after the
        library's skill it looks most like, one skill to a run."""
        sequence = np.full(features.frames, BACKGROUND, dtype=np.int64)
        if len(stream) == 1:
            for start, end in found[:1] if stream[0] not in self.dataset.header.get("may_repeat", []) else found:
                sequence[start:end] = 0
            return sequence
        skills = [label for label in stream if label in self.library]
        if not found or not skills:
            return sequence
        cost = np.zeros((len(found), len(skills)))
        for i, (start, end) in enumerate(found):
            motion, change = descriptor(features, start, end)
            for j, label in enumerate(skills):
                exemplar_motion, exemplar_change = self.library[label][1]
                cost[i, j] = cosine_distance(motion, exemplar_motion) + cosine_distance(change, exemplar_change)
        for i, j in zip(*linear_sum_assignment(cost)):
            start, end = found[i]
            sequence[start:end] = stream.index(skills[j])
        return sequence
