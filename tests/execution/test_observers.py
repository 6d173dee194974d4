"""Observers that cannot cheat: a learned observer's input holds frames, sound and times only; the
greeting's ground truth lists every human event; the oracle applies the study's validity rule."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from greeting_segments import write_greeting_dataset

from execution.observers import GroundTruth, TruthEvent, build_observer, observer_names, register_observer
from execution.observers import ObserverOptions
from execution.observers.oracle import OracleObserver
from execution.runtime import ObserverSpec
from execution.tasks.greeting import GreetingScenario, GreetingSession, run_greeting_episode
from execution.rollout import rollout_seeds
from learning.perception.observer import Observer
from learning.perception.window import PerceptionWindow
from learning.policies.factory import make_policy
from learning.train import train_model
from sim.tasks.greeting.protocol import RESPONSE_MODALITIES, SessionPlan, sample_participants


class RecordingObserver(Observer):
    """A stand-in for a learned classifier: says NULL, and keeps every argument it was given."""

    calls: list[tuple] = []

    def observe(self, *args, **kwargs) -> str:
        RecordingObserver.calls.append((args, kwargs))
        return "NULL"


def test_the_perception_window_has_no_field_for_the_truth():
    assert {f.name for f in dataclasses.fields(PerceptionWindow)} == {
        "start_s", "end_s", "frame_times", "frames", "audio", "audio_rate"}


def test_a_learned_observer_in_the_loop_receives_frames_sound_and_times_only(tmp_path):
    model = train_model("greeting", write_greeting_dataset(tmp_path / "data"), tmp_path / "model")
    policy = make_policy(model, action_end="reported")
    register_observer("recording", lambda options: RecordingObserver())
    RecordingObserver.calls.clear()
    record = run_greeting_episode(policy, 0, rollout_seeds(0, 1)[0], ObserverSpec("recording"), 32, 24)
    assert record["windows"] == len(RecordingObserver.calls) > 10
    for args, kwargs in RecordingObserver.calls:
        assert kwargs == {} and len(args) == 1 and type(args[0]) is PerceptionWindow
        window = args[0]
        assert window.frames.shape[1:] == (24, 32, 3) and window.audio is not None
        assert not any(isinstance(getattr(window, f.name), (GroundTruth, TruthEvent, tuple))
                       for f in dataclasses.fields(window))
    # Seeing nothing, the robot never hears a response: it prompts and aborts, as the protocol says.
    assert record["actions"][-1] == "abort"


def test_the_ground_truth_observers_are_registered_by_name():
    assert {"oracle", "noisy"} <= set(observer_names())
    options = ObserverOptions(5 / 15, np.random.default_rng(0), {}, RESPONSE_MODALITIES)
    assert isinstance(build_observer("oracle", options), OracleObserver)


def _session(modalities, compliant, style=""):
    person = sample_participants(1, np.random.default_rng(3))[0]
    plan = SessionPlan(compliant, modalities, 0 if compliant else -1, style)
    scenario = GreetingScenario(person, plan, max_prompts=1)
    return GreetingSession(scenario, np.random.default_rng(1), np.random.default_rng(2), 20, 7, render=False)


@pytest.mark.parametrize("modalities, compliant, style, kinds", [
    (("gaze",), False, "silent", {"gaze"}),
    ((), False, "fidget", {"fidgeting"}),
    (("gaze", "speech"), True, "", {"gaze", "speech"}),
])
def test_the_greeting_truth_lists_every_human_event_and_the_oracle_judges_them(modalities, compliant, style, kinds):
    session = _session(modalities, compliant, style)
    oracle = OracleObserver(5 / 15, RESPONSE_MODALITIES)
    session.start_action("sd")
    classes = []
    while session.world.t < 12.0:
        window = session.next_window()
        classes.append(oracle.observe(window, session.truth()))
    truth = session.truth()
    human = {e.kind for e in truth.events if e.actor == "human"}
    assert kinds <= human
    if compliant:
        assert "HUMAN" in classes  # the speech is a valid response
        response = [e for e in truth.events if e.kind == "speech"][0]
        assert response.start_s > truth.events[0].end_s  # it follows the sd
    else:
        assert "HUMAN" not in classes  # gaze alone or fidgeting is not a response (the study's rule)
    session.close()
