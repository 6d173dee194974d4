"""Few-shot segmentation: K labelled demonstrations teach a frame classifier, decoded over time.

A stream of a person's label (the greeting's ``response``) gets the label-free person detector
(:mod:`learning.segmentation.label_free`), its threshold the one that scores best on the K
labelled episodes: with K = 1 to 3 the person's activity is too few examples for a classifier of its
own, and the people of the other episodes are new ones. A stream of the robot's skills gets a
multinomial logistic regression over per-frame features (:func:`frame_matrix`), trained on every
frame of the K labelled episodes, with the background as a class. Its posteriors over an unlabelled episode, divided by the class priors, are
decoded by a sticky Viterbi (:func:`learning.segmentation.segmenter.sticky_viterbi`) whose stay
probability is one less the inverse of the labelled runs' mean length; the decoded runs become
segments under the dataset's label rules. The robot's logged actions are copied from the log.

Not dynamic time warping: a demonstration of another order (tea's varied order) or another course
(a greeting answered at the sd or only after the prompt) has no global alignment to a labelled one,
while a frame classifier needs none.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from formats.dataset import Dataset, Episode, Segment
from formats.errors import DatasetError
from learning.segmentation.features import FrameFeatures, smooth
from learning.segmentation.label_free import LabelFreeConfig, person_activity, person_sequence
from learning.segmentation.metrics import BACKGROUND, frame_labels, runs, score
from learning.segmentation.segmenter import (FeaturesOf, Segmenter, Setting, log_of,
                                             logged_labels, sticky_viterbi, streams_to_find, to_segments)


@dataclass(frozen=True)
class FewShotConfig:
    """The few-shot method's settings (chosen on the development seeds, docs/segmentation.md)."""

    context_s: float = 1.0  # the motion and sound are averaged over this window around each frame
    regularisation: float = 0.05  # the logistic regression's C (inverse L2 strength)
    thresholds: tuple[float, ...] = (2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 14.0)  # a person's detector: tried


def frame_matrix(features: FrameFeatures, fps: float, config: FewShotConfig) -> np.ndarray:
    """The skill classifier's input, a row a frame: the frame's change from the episode's first
    frame, and where and how much it moves around that frame."""
    width = max(1, int(round(config.context_s * fps)))
    return np.hstack([features.appearance - features.appearance[:1], smooth(features.motion, width),
                      smooth(features.motion_energy(), width)[:, None]])


class FewShotSegmenter(Segmenter):
    """Segments learned from the K labelled episodes' frames."""

    name = "few-shot"

    def __init__(self, config: FewShotConfig | None = None):
        self.config = config or FewShotConfig()
        self.models: list = []

    def _acting(self, episode: Episode, frames: int) -> np.ndarray:
        return frame_labels(log_of(episode, self.dataset), list(logged_labels(self.dataset)), frames) != BACKGROUND

    def fit(self, setting: Setting, features_of: FeaturesOf) -> None:
        self.dataset = dataset = setting.dataset
        episodes = [e for e in dataset.episodes if e.index in set(setting.labelled)]
        if not episodes:
            raise DatasetError(f"{dataset.root}: few-shot segmentation needs at least one labelled episode")
        self.models = []
        for stream in streams_to_find(dataset):
            if dataset.actors[stream[0]] == "human":
                if len(stream) > 1:
                    raise DatasetError(f"{dataset.root}: few-shot segmentation finds one person's label per stream")
                self.models.append((stream, self._fit_person(stream, episodes, features_of)))
            else:
                self.models.append((stream, self._fit_skills(stream, episodes, features_of)))

    def _fit_person(self, stream: tuple[str, ...], episodes: list[Episode], features_of: FeaturesOf) -> LabelFreeConfig:
        """The label-free person detector with the threshold that scores best (F1@50, then MoF) on the
        labelled episodes."""
        fps = self.dataset.fps
        cases = []
        for episode in episodes:
            features = features_of(episode)
            cases.append((person_activity(features, self._acting(episode, features.frames), fps, LabelFreeConfig()),
                          frame_labels(episode.segments, list(stream), features.frames)))
        best, chosen = None, LabelFreeConfig()
        for threshold in self.config.thresholds:
            config = dataclasses.replace(LabelFreeConfig(), threshold=threshold)
            result = score((person_sequence(activity, fps, config), truth) for activity, truth in cases)
            key = (result.f1[0.5], result.mof)
            if best is None or key > best:
                best, chosen = key, config
        return chosen

    def _fit_skills(self, stream: tuple[str, ...], episodes: list[Episode], features_of: FeaturesOf) -> tuple:
        from sklearn.linear_model import LogisticRegression
        from sklearn.preprocessing import StandardScaler

        inputs = [frame_matrix(features_of(e), self.dataset.fps, self.config) for e in episodes]
        targets = [frame_labels(e.segments, list(stream), len(x)) + 1 for e, x in zip(episodes, inputs)]
        x, y = np.vstack(inputs), np.concatenate(targets)
        classes = np.unique(y)
        scaler = StandardScaler().fit(x)
        model = None
        if len(classes) > 1:
            model = LogisticRegression(C=self.config.regularisation, max_iter=2000).fit(scaler.transform(x), y)
        segments = [end - start for t in targets for _, start, end in runs(t - 1)]
        gaps = [end - start for t in targets for _, start, end in runs(np.where(t == 0, 0, BACKGROUND))]
        mean_run = max(2.0, float(np.mean(segments + gaps)))
        prior = np.array([np.mean(y == c) for c in classes])
        # Runs under half the shortest labelled segment are flicker, not segments.
        min_frames = max(1, min(segments) // 2) if segments else 1
        return scaler, model, classes, prior, 1.0 - 1.0 / mean_run, min_frames

    def segment(self, episode: Episode, features: FrameFeatures | None) -> list[Segment]:
        assert features is not None
        dataset: Dataset = self.dataset
        found = list(log_of(episode, dataset))
        for stream, model in self.models:
            if isinstance(model, LabelFreeConfig):
                activity = person_activity(features, self._acting(episode, features.frames), dataset.fps, model)
                found += to_segments(person_sequence(activity, dataset.fps, model), stream, dataset, episode)
                continue
            scaler, classifier, classes, prior, stay, min_frames = model
            if classifier is None:  # the labelled episodes show one class only
                sequence = np.full(features.frames, int(classes[0]) - 1)
            else:
                posterior = classifier.predict_proba(scaler.transform(frame_matrix(features, dataset.fps, self.config)))
                sequence = np.asarray(classes)[sticky_viterbi(np.log(posterior + 1e-9) - np.log(prior), stay)] - 1
            found += to_segments(np.where(sequence < 0, BACKGROUND, sequence), stream, dataset, episode, min_frames)
        return sorted(found, key=lambda s: (s.start_s, s.end_s))
