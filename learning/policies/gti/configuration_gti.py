"""Hyper-parameters of the GTI-like baseline (Mandlekar et al. 2020's high-level planner, as the MSS
paper compares against it): a conditional VAE that proposes the next goal from the current frame's
embedding. Values marked "ours" are not GTI's (GTI plans in images at 84x84, with its own encoder)."""

from __future__ import annotations

from dataclasses import dataclass

from learning.perception.labels import WindowSpec
from learning.configuration import ConfigFile


@dataclass
class GtiConfig(ConfigFile):
    type: str = "gti"
    image_size: int = 64  # ours: frames resized to 64x64 for the ResNet-18 encoder (GTI: 84x84)
    embedding: int = 64  # ours: the encoder's output
    latent: int = 8  # ours: the cVAE's latent size
    encoder_epochs: int = 6  # ours: the encoder learns the sub-task in progress, frame by frame
    frames_per_segment: int = 16  # ours: frames of each segment per encoder epoch
    batch_size: int = 32
    learning_rate: float = 1e-3
    cvae_epochs: int = 400  # ours: full-batch Adam steps of the cVAE
    beta: float = 0.01  # ours: the KL term's weight
    # ours: the observation of a decision is a frame from this long before the sub-task starts
    # until half a second into it (the loop decides once the robot is idle)
    observation_before_s: float = 1.5
    seed: int = 0
    threads: int = 2
    window_frames: int = 10
    stride_frames: int = 10
    fps: float = 10.0
    test_fraction: float = 0.25
    split_seed: int = 0

    def __post_init__(self) -> None:
        checks = [
            (self.type == "gti", f"type must be 'gti', got {self.type!r}"),
            (self.image_size >= 32, "image_size must be >= 32"),
            (self.embedding > 0 and self.latent > 0, "embedding and latent must be > 0"),
            (self.encoder_epochs > 0 and self.cvae_epochs > 0 and self.frames_per_segment > 0,
             "encoder_epochs, cvae_epochs and frames_per_segment must be > 0"),
            (self.batch_size > 0 and self.learning_rate > 0 and self.beta >= 0, "batch_size, learning_rate > 0, beta >= 0"),
            (self.observation_before_s >= 0, "observation_before_s must be >= 0"),
            (self.threads > 0, "threads must be > 0"),
            (self.window_frames > 0 and self.stride_frames == self.window_frames,
             "window_frames must be > 0 and stride_frames equal to it"),
            (self.fps > 0 and 0.0 < self.test_fraction < 1.0, "fps > 0 and test_fraction in (0, 1)"),
        ]
        for ok, message in checks:
            if not ok:
                raise ValueError(f"GtiConfig: {message}")

    @property
    def windows(self) -> WindowSpec:
        return WindowSpec(self.window_frames, self.stride_frames, max(1, self.window_frames // 2))
