"""The tea's feature-constrained max-entropy policy in the closed loop: the camera in, a sub-task out.

The MSS paper's robot (section III-C) watches the table; when it is idle, the features of the most
recent frames, each reduced to its maximum, are the state of a stochastic policy over sub-tasks
(equation 6, fitted in :mod:`learning.policies.maxent.fit`). Here that is a :class:`VisualPolicy`: the loop
gives it nothing but :class:`CameraFrames`, and asks it for a sub-task while the robot is idle.

**The state at a decision** is the one :mod:`learning.policies.feature_state` trains on, built from the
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
the policy's own decision times; the loop asks for a decision only while the robot is idle, so
the span is the attempt's, with up to a second of waiting. An attempt that fails late, after most
of its duration, is not caught this way. A ``model.json`` without ``durations_s`` takes every
attempt as done.

On disk (``tlfd train tea --features [--policy maxent]``): ``config.json`` (``"type": "maxent"``,
:class:`~learning.policies.maxent.configuration_maxent.MaxEntConfig`), ``model.json`` (the terminal
sub-tasks, the training split) and ``features/`` (the backbone, thresholds, rankings and the fitted
lambdas in ``features/policies.json``).
"""

from __future__ import annotations

from learning.policies.feature_policy import FeaturePolicy
from learning.policies.maxent.configuration_maxent import MaxEntConfig


class MaxEntFeaturePolicy(FeaturePolicy):
    """The feature-constrained max-entropy policy (equation 6)."""

    type = "maxent"
    config_class = MaxEntConfig
    scorer_name = "maxent"
