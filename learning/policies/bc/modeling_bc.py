"""The MSS paper's behaviour-cloning baseline in the closed loop: the max-entropy policy's camera,
features and states (:mod:`learning.policies.feature_policy`), a small network
(:func:`learning.policies.bc.network.fit_bc`: 70% of the demonstrations to train on, 30% to validate, Adam,
stopped when the validation loss stops falling) in place of the log-linear model."""

from __future__ import annotations

from learning.policies.bc.configuration_bc import BcConfig
from learning.policies.feature_policy import FeaturePolicy


class BcFeaturePolicy(FeaturePolicy):
    type = "bc"
    config_class = BcConfig
    scorer_name = "bc"
