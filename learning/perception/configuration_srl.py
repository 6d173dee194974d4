"""Hyper-parameters of TR-LfD's spatial reasoning layer (SRL): the window classifiers of the greeting.

Defaults follow TR-LfD (Carpio et al., RO-MAN 2019, sections IV-B and V-C) where the paper says:
20-frame windows every 7 frames, 64x64 grayscale optical flow, a 128-bin mel spectrogram, a CNN
per modality followed by an LSTM and a fully connected layer, three classes; the rest is ours.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from formats.errors import ModelError
from learning.perception.features import FeatureSpec


@dataclass
class SrlConfig:
    """Every hyper-parameter of training the two window classifiers and fusing them."""

    features: FeatureSpec = field(default_factory=FeatureSpec)
    # Windows as the ITBN-RM reads them (TR-LfD code: 20 frames, stride 7); a window shows a
    # segment's actor when they overlap by at least 5 frames (ours, as ItbnConfig).
    window_frames: int = 20
    stride_frames: int = 7
    min_overlap_frames: int = 5
    # Each network: per-frame CNN features of this width, then an LSTM of this size (ours: small,
    # for the 2-core CPU; the paper's CNNs were larger).
    cnn_features: int = 64
    lstm_hidden: int = 64
    # Adam, a class-weighted cross-entropy (NULL dominates), early stopping on the validation
    # participants (ours).
    epochs: int = 12
    batch_size: int = 32
    learning_rate: float = 1e-3
    patience: int = 3
    # Augmentation of the video windows: each training window is mirrored with probability 1/2
    # (the flow images flipped left to right, their x component negated). Brightness changes are
    # left out: dense flow of a uniformly brighter frame is nearly the same (ours).
    mirror: bool = True
    # Participants of the training groups kept for validation (early stopping, the fusion choice,
    # the ITBN's observation probabilities): at least one.
    validation_fraction: float = 0.25
    seed: int = 0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str) -> "SrlConfig":
        try:
            features = FeatureSpec(**data.pop("features", {}))
            return cls(features=features, **data)
        except TypeError as error:
            raise ModelError(f"{source}: {error}") from None
