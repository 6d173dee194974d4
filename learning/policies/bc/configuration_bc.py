"""Hyper-parameters of the MSS paper's behaviour-cloning baseline: the max-entropy policy's features
and loop, a small network in place of the log-linear model (70/30 split, Adam, early stopping:
:func:`learning.policies.bc.network.fit_bc`)."""

from __future__ import annotations

from dataclasses import dataclass

from learning.policies.maxent.configuration_maxent import FeaturePolicyConfig


@dataclass
class BcConfig(FeaturePolicyConfig):
    type: str = "bc"

    @classmethod
    def expected_type(cls) -> str:
        return "bc"
