"""Hyper-parameters of the DRQN baseline, the deep recurrent Q-network that learns the greeting end to end.

Defaults follow the DRQN paper (Clark-Turner and Begum, "Deep recurrent Q-learning of behavioral
intervention delivery by a robot from demonstration data", RO-MAN 2017) where it says; the others
are marked as ours, most of them sized for training on two CPU cores.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from formats.errors import ModelError
from formats.jsonfile import read_json_object
from learning.configuration import ConfigFile
from learning.perception.labels import WindowSpec



@dataclass
class DrqnConfig(ConfigFile):
    """Every hyper-parameter of training the DRQN and of running its policy."""

    # The policy type this configuration belongs to (learning.policies.factory).
    type: str = "drqn"
    # Each stream's frames are resized to this square (the paper: 80x80).
    image_size: int = 80
    # The three CNN stacks, one per stream, same shape, separate weights (the paper's Fig. 3):
    # 8x8 stride 4 with 64 filters, 4x4 stride 2 with 128, 3x3 stride 1 with 128, ReLU between.
    conv1_filters: int = 64
    conv2_filters: int = 128
    conv3_filters: int = 128
    # Two stacked batch-normalised LSTM layers (Cooijmans et al.) of 128 units (the paper).
    lstm_units: int = 128
    lstm_layers: int = 2
    # The normalisations' initial gain: Cooijmans et al. start at 0.1 to keep the gates off
    # saturation over long training; ours starts at 1, since from 0.1 the network learns next to
    # nothing in the few epochs two cores allow.
    batch_norm_gain: float = 1.0
    # Q-learning (the paper): discount 0.9, Adam, mini-batches of 10 demonstrations.
    gamma: float = 0.9
    learning_rate: float = 1e-3  # ours (the paper does not say; 1e-4 barely moves the weights in so few updates)
    batch_size: int = 10
    # The paper trained 38 epochs; leave-one-participant-out trains one model per participant,
    # which at 38 epochs each is too long for two cores, so ours is fewer (the epochs of every
    # fold and of the model are the same).
    epochs: int = 4
    # The target network is copied from the online network every this many updates (ours: the
    # authors' code defined the copy but never ran it; about one sync per 20 states' worth of updates).
    target_sync_updates: int = 20
    # Rewards (the paper): positive for the demonstrated action, none for any other.
    reward_correct: float = 1.0
    reward_wrong: float = 0.0
    # Loss on the Q-value of each experience's action: "huber" or "mse" (the paper's eq. 2).
    loss: str = "huber"
    # Frames: every frame_stride-th video frame of a listening window (ours: 15 / 6 = 2.5 frames a
    # second), at most max_frames of them (the last 2.4 s, which hold the end of a response: the
    # demonstrator rewards 0.4-1.2 s after it ends), to fit the CPU budget.
    frame_stride: int = 6
    max_frames: int = 6
    # Audio: an FIR band-pass before the spectrogram (the paper's FIR noise filter; ours: 101 taps,
    # 100 Hz to 4 kHz, the band of speech), then spectral subtraction and a log-mel spectrogram as in
    # learning.perception.features; each frame's image is the last audio_context_frames frames of
    # sound, audio_columns_per_frame columns each, mel bands = image_size.
    fir_taps: int = 101
    fir_low_hz: float = 100.0
    fir_high_hz: float = 4000.0
    audio_context_frames: int = 20
    audio_columns_per_frame: int = 4
    # A listening window's sound begins where the window does, at the end of the robot's action
    # (ours). The paper's state is the observation that follows the action; with the context
    # reaching back 1.33 s, the first frames after an action held the tail of the robot's own
    # sd or prompt, which only reward states had (a reward may come right after the action, a
    # prompt or abort only after 4 s of waiting), so the network learned "a voice: reward" and
    # rewarded silent participants in the loop (docs/drqn.md). Where the window is younger than
    # the context, its sound so far is repeated to fill it, not zeros: digital silence would be a
    # cue of its own. False: the context reaches back into the action (models trained before).
    audio_from_action_end: bool = True
    # Depth: millimetres mapped linearly from [depth_near_mm, depth_far_mm] to [0, 1] (ours).
    depth_near_mm: float = 500.0
    depth_far_mm: float = 3500.0
    # Augmentation: each training sequence is mirrored left-right (video and depth) with this
    # probability, which doubles the data in expectation as the paper's mirrored copies did,
    # without doubling an epoch's cost (ours).
    mirror_probability: float = 0.5
    # In the loop: after each sd or prompt the DRQN listens; it rewards as soon as reward has the
    # highest Q-value, and otherwise acts once the listening has lasted this quantile of the
    # demonstrations' listening windows that did not end in a reward (ours; the paper parsed
    # recordings whose ends were given).
    listen_quantile: float = 0.9
    # Observation windows of the loop (TR-LfD's 20 frames every 7) and the dataset's frame rate
    # (training sets it).
    window_frames: int = 20
    stride_frames: int = 7
    fps: float = 15.0
    # Participants held out from the model trained by `tlfd train` (as the ITBN-RM's split), and the
    # seeds of the split and of training (weights, batches, mirroring).
    test_fraction: float = 0.25
    split_seed: int = 0
    seed: int = 0
    # torch threads while `tlfd train` trains (ours: a two-core CPU). A leave-one-out fold and the
    # loop's decisions run on one: each runs in a worker process beside others (learning.threads).
    threads: int = 2

    def __post_init__(self) -> None:
        checks = [
            (self.type == "drqn", f"type must be 'drqn', got {self.type!r}"),
            (self.image_size >= 36, "image_size must be >= 36 (the three convolutions need it)"),
            (min(self.conv1_filters, self.conv2_filters, self.conv3_filters, self.lstm_units) >= 1,
             "filters and lstm_units must be >= 1"),
            (self.lstm_layers >= 1, "lstm_layers must be >= 1"),
            (0.0 <= self.gamma < 1.0, "gamma must be in [0, 1)"),
            (self.learning_rate > 0, "learning_rate must be > 0"),
            (self.batch_size >= 2, "batch_size must be >= 2 (batch normalisation needs two)"),
            (self.epochs >= 1, "epochs must be >= 1"),
            (self.target_sync_updates >= 1, "target_sync_updates must be >= 1"),
            (self.loss in ("huber", "mse"), f"loss must be 'huber' or 'mse', got {self.loss!r}"),
            (self.frame_stride >= 1 and self.max_frames >= 1, "frame_stride and max_frames must be >= 1"),
            (self.fir_taps >= 3 and self.fir_taps % 2 == 1, "fir_taps must be odd and >= 3"),
            (0 < self.fir_low_hz < self.fir_high_hz, "need 0 < fir_low_hz < fir_high_hz"),
            (self.audio_context_frames >= 1 and self.audio_columns_per_frame >= 1,
             "audio_context_frames and audio_columns_per_frame must be >= 1"),
            (self.depth_near_mm < self.depth_far_mm, "depth_near_mm must be below depth_far_mm"),
            (0.0 <= self.mirror_probability <= 1.0, "mirror_probability must be in [0, 1]"),
            (0.0 <= self.listen_quantile <= 1.0, "listen_quantile must be in [0, 1]"),
            (self.window_frames > 0 and self.stride_frames > 0, "window_frames and stride_frames must be > 0"),
            (self.fps > 0, "fps must be > 0"),
            (0.0 < self.test_fraction < 1.0, "test_fraction must be in (0, 1)"),
            (self.threads >= 1, "threads must be >= 1"),
        ]
        for ok, message in checks:
            if not ok:
                raise ValueError(f"DrqnConfig: {message}")

    @property
    def windows(self) -> WindowSpec:
        return WindowSpec(self.window_frames, self.stride_frames, min(5, self.window_frames))


def saved_config(model_dir: str | Path) -> DrqnConfig:
    """The configuration a DRQN model folder was trained with. A model saved before a field existed
    was trained as without it: ``audio_from_action_end`` false (its windows' sound reached back into
    the robot's action)."""
    path = Path(model_dir) / "config.json"
    saved = read_json_object(path, ModelError)
    saved.setdefault("audio_from_action_end", False)
    return DrqnConfig.from_dict(saved, source=str(path))
