"""run_demonstration streams its frames: to the sink when there is one, nowhere otherwise."""

import dataclasses

import numpy as np

from sim.tasks.greeting.protocol import plan_sessions, sample_participants
from sim.tasks.greeting.session import GreetingConfig, SessionRecord, run_demonstration


def _session(frame_sink=None):
    rng = np.random.default_rng(3)
    person = sample_participants(1, rng)[0]
    plan = plan_sessions(18, 12, 1, rng)[0]
    config = GreetingConfig(width=32, height=24, fps=5)
    return run_demonstration(person, plan, np.random.default_rng(0), config, np.random.default_rng(1),
                             frame_sink=frame_sink)


def test_a_record_keeps_no_frames():
    assert "frames" not in {f.name for f in dataclasses.fields(SessionRecord)}


def test_frames_go_to_the_sink_or_are_only_counted():
    shapes = []
    streamed = _session(frame_sink=lambda frame: shapes.append(frame.shape))
    assert streamed.frame_count == len(shapes) > 0
    assert set(shapes) == {(24, 32, 3)}
    counted = _session()
    assert counted.frame_count == streamed.frame_count
    assert counted.actions == streamed.actions and counted.duration_s == streamed.duration_s
    assert not hasattr(counted, "frames")
