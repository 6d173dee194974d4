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
- *done*: for each sub-task, 1 once the policy chose it and saw it done (below).
- The background of the backbone's input is the first frame the policy saw.

What the policy receives: the frames and their times, and the question ``decide(t)``, asked only
while the robot is idle (so the frames between two decisions are one attempt at the sub-task it
chose: the robot knows when its own motion ended). It remembers its own choices. It is never told
whether a sub-task worked.

The policy picks the most probable sub-task (the policy's mode; ties: the first label) among those
it may choose: as in every demonstration, each sub-task once (not one it saw done), and a terminal
one only once it saw every other demonstrated sub-task done. A frame the camera lost is simply
absent; with no frame since the last decision the policy waits (a camera that loses every frame
gets no decision, and the episode times out).

**Whether the attempt happened** is seen: at each decision after the first, the completion check
(:mod:`learning.policies.completion`, learned from the demonstrations' frames) reads the clip of
the attempt just made. Judged done, the sub-task enters *done* and the clip becomes *recent*.
Judged not done (a failed skill: the frames of a failed attempt look like the sub-task begun, and
the R-GCN reads them as that sub-task), its frames are set aside, the memory (*history*, *done*)
stays as it was before it, and the policy decides again from the state it decided on last time: it
chooses the same sub-task again, and retries. ``config.json``'s ``attempt_check`` keeps the check
of before as an ablation: ``"timed"`` takes an attempt as not done when its frames span less than
``attempt_share`` (0.9) of the sub-task's shortest duration in the training demonstrations
(``model.json``'s ``durations_s``), which reads the robot's "my motion ended" as a failure detector;
``"none"`` takes every attempt as done.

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
