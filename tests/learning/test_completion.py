"""The completion check (learning/policies/completion.py) on hand-made reduced maps, and the feature
policy's rule that a terminal sub-task waits until every other one is seen done."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np

from formats.dataset import Episode, Segment
from learning.policies.completion import (
    CompletionCheck,
    attempt_description,
    broken_off_indices,
    episode_examples,
    fit_completion,
)
from learning.policies.feature_policy import FeaturePolicy
from learning.policies.maxent.configuration_maxent import MaxEntConfig
from learning.policies.pretrained import CameraFrames

LABELS = ("pour", "stir", "finish")
B = 4  # features: 0 fires while pouring, 1 once the cup is full (an effect), 2 while stirring, 3 noise


def _episode(index: int, rng: np.random.Generator) -> tuple[Episode, np.ndarray]:
    """An episode of pour [10, 40), stir [45, 75), finish [80, 90), and its reduced map: stir leaves
    no trace in the frames after it, pouring leaves feature 1 high."""
    rows = rng.uniform(0.0, 0.3, size=(100, B))
    rows[10:40, 0] += 1.0 + np.linspace(0, 1, 30)  # the pour, strongest at its end
    rows[35:, 1] += 1.0  # the cup full from near the pour's end on
    rows[58:72, 2] += 1.5  # the spoon going round, in the middle of the stir
    segments = tuple(Segment(label, "robot", a / 10, b / 10, a, b)
                     for label, a, b in (("pour", 10, 40), ("stir", 45, 75), ("finish", 80, 90)))
    return Episode(index, Path(f"/nowhere/{index}"), segments, {}), rows


def test_the_description_is_each_features_peak_and_its_end_less_its_start():
    rows = np.array([[0.0, 2.0], [4.0, 2.0], [1.0, 6.0], [1.0, 6.0]] * 4)
    description = attempt_description(rows, np.array([2.0, 2.0]))
    np.testing.assert_allclose(description[:2], [2.0, 3.0])  # max / threshold
    # The mean of the last 2 of 16 rows less that of the first 2, over the threshold.
    np.testing.assert_allclose(description[2:], [(1.0 - 2.0) / 2, (6.0 - 2.0) / 2])


def test_a_broken_off_attempt_goes_part_of_the_way_and_back():
    indices = broken_off_indices(10, 50, 0.25, 20)
    assert len(indices) == 20 and indices[0] == 10 == indices[-1] and indices.max() == 19


def test_the_check_learned_from_demonstrations_tells_done_from_not_done_on_an_unseen_episode():
    rng = np.random.default_rng(0)
    thresholds = np.full(B, 0.5)
    examples: dict = {}
    for index in range(6):
        episode, rows = _episode(index, rng)
        for label, (done, undone) in episode_examples(episode, LABELS, rows, thresholds, 16).items():
            examples.setdefault(label, ([], []))[0].extend(done)
            examples[label][1].extend(undone)
    assert {label: (len(d), len(u)) for label, (d, u) in examples.items()} == {
        label: (6, 6 * 4) for label in LABELS}  # a segment, three broken off, the idle second before it
    check = fit_completion(examples, LABELS, 2 * B)
    restored = CompletionCheck.from_dict(check.to_dict(), LABELS, 2 * B)
    _, rows = _episode(99, np.random.default_rng(7))
    for label, (start, end) in {"pour": (10, 40), "stir": (45, 75)}.items():
        full = attempt_description(rows[np.linspace(start, end - 1, 16).round().astype(int)], thresholds)
        assert restored.probability(label, full) > 0.7, label
        for share in (0.2, 0.4):  # a grasp that slipped early, an attempt that failed midway
            broken = attempt_description(rows[broken_off_indices(start, end, share, 16)], thresholds)
            assert restored.probability(label, broken) < 0.3, (label, share)
        idle = attempt_description(rows[np.linspace(start - 5, start - 1, 16).round().astype(int)], thresholds)
        assert restored.probability(label, idle) < 0.3, label


class _Scorer:
    """Always prefers ``finish``, then ``stir``: a policy that would end the task at once."""

    def probabilities(self, states: np.ndarray) -> np.ndarray:
        return np.tile([0.1, 0.3, 0.6], (len(states), 1))


def _policy(done_probability: dict[str, float]) -> FeaturePolicy:
    model = SimpleNamespace(labels=LABELS, thresholds=np.ones(B), config=SimpleNamespace(image_size=8, clip_frames=4),
                            reduced_map=lambda clip, background: np.zeros((len(clip), B)))
    # A check that reads no frames: its bias alone says how sure it is that each sub-task got done.
    logit = {label: np.log(p / (1 - p)) for label, p in done_probability.items()}
    check = CompletionCheck(LABELS, np.zeros((3, 2 * B)), np.array([logit[label] for label in LABELS]))
    record = {"terminal": ["finish"], "demonstrated": list(LABELS), "training": {}}
    return FeaturePolicy(MaxEntConfig(top_features=2), record, model, [0, 1], _Scorer(), check)


def _attempt(policy: FeaturePolicy, t: float) -> str:
    policy.see(CameraFrames(np.array([t - 0.2, t - 0.1]), np.zeros((2, 8, 8, 3), np.uint8)))
    return policy.decide(t)


def test_the_terminal_sub_task_waits_until_every_other_one_is_seen_done():
    policy = _policy({"pour": 0.9, "stir": 0.2, "finish": 0.9})
    # First decision: nothing done, so the terminal sub-task is held back though it is the most probable.
    assert _attempt(policy, 1.0) == "stir"
    assert not policy.allowed(policy._done)[LABELS.index("finish")]
    # The check does not see the stir happen: it is tried again, never finish.
    assert _attempt(policy, 2.0) == "stir" and _attempt(policy, 3.0) == "stir"
    assert "taken as not done" in policy.snapshot(3.0).text
    # Seen done: stir is not chosen again, and finish still waits for pour.
    policy.completion = _policy({"pour": 0.9, "stir": 0.9, "finish": 0.9}).completion
    assert _attempt(policy, 4.0) == "pour"
    assert _attempt(policy, 5.0) == "finish"
    assert "done (its own choices it saw done): pour, stir" in policy.snapshot(5.0).text


def test_the_timed_and_none_ablations_take_the_attempt_as_done_without_the_check():
    policy = _policy({"pour": 0.01, "stir": 0.01, "finish": 0.01})
    policy.config.attempt_check = "none"
    assert [_attempt(policy, t) for t in (1.0, 2.0, 3.0)] == ["stir", "pour", "finish"]
    policy = _policy({"pour": 0.01, "stir": 0.01, "finish": 0.01})
    policy.config.attempt_check = "timed"
    policy.record["durations_s"] = {"stir": 10.0}
    assert [_attempt(policy, t) for t in (1.0, 2.0)] == ["stir", "stir"]  # 1 s is too short for a stir


def test_a_sub_task_a_recipe_repeats_is_chosen_until_seen_done_as_often_as_demonstrated():
    # The demonstrations stirred twice (a recipe's repeat: model.json's repeats).
    policy = _policy({"pour": 0.9, "stir": 0.9, "finish": 0.9})
    policy.record["repeats"] = {"pour": 1, "stir": 2, "finish": 1}
    assert policy.demonstrated_repeats("stir") == 2 and policy.demonstrated_repeats("pour") == 1
    assert _attempt(policy, 1.0) == "stir"
    assert _attempt(policy, 2.0) == "stir"  # seen done once: a second stir is still to do
    assert policy._done[LABELS.index("stir")] == 1.0
    assert _attempt(policy, 3.0) == "pour"  # twice: done; the terminal one still waits for pour
    assert policy._done[LABELS.index("stir")] == 2.0
    assert _attempt(policy, 4.0) == "finish"


def test_the_demonstrations_counts_are_the_most_times_one_demonstration_did_each():
    from learning.policies.feature_policy import demonstrated_counts

    def episode(*labels):
        return Episode(0, Path("/nowhere"), tuple(Segment(label, "robot", k, k + 0.5, 10 * k, 10 * k + 5)
                                                  for k, label in enumerate(labels)), {})

    assert demonstrated_counts([episode("pour", "stir", "stir", "finish"), episode("pour", "stir", "finish")]) == {
        "finish": 1, "pour": 1, "stir": 2}


def test_a_later_instance_waits_for_what_every_demonstration_had_done_before_it():
    from learning.policies.feature_policy import instance_requirements

    def episode(*labels):
        return Episode(0, Path("/nowhere"), tuple(Segment(label, "robot", k, k + 0.5, 10 * k, 10 * k + 5)
                                                  for k, label in enumerate(labels)), {})

    needs = instance_requirements([episode("pour", "sugar", "stir", "sugar", "stir", "finish"),
                                   episode("sugar", "stir", "sugar", "pour", "stir", "finish")])
    # Before the second sugar: one stir in both (pour in only one); before the second stir: both sugars and pour.
    assert needs == {"stir": {"2": {"pour": 1, "sugar": 2}}, "sugar": {"2": {"stir": 1}}}
    assert instance_requirements([episode("pour", "stir", "finish")]) == {}  # nothing repeats: nothing to wait for

    policy = _policy({"pour": 0.9, "stir": 0.9, "finish": 0.9})
    policy.record["repeats"] = {"pour": 2, "stir": 1, "finish": 1}
    policy.record["instance_requires"] = {"pour": {"2": {"stir": 1}}}
    pour = LABELS.index("pour")
    assert policy.allowed(np.array([0.0, 0.0, 0.0]))[pour]  # the first pour waits for nothing
    assert not policy.allowed(np.array([1.0, 0.0, 0.0]))[pour]  # the second waits for the stir
    assert policy.allowed(np.array([1.0, 1.0, 0.0]))[pour]
    del policy.record["instance_requires"]
    assert policy.allowed(np.array([1.0, 0.0, 0.0]))[pour]  # without the rule the count alone allows it
