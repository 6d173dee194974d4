"""Hyper-parameters of the tea's temporally grounded features (the MSS paper, sections III-A and IV-B).

The paper fine-tuned an ImageNet VGG-16 on 224x224 frames, with a bottleneck from 2048 to 32
features, Adam at 1e-3 for 50 epochs, and trained the R-GCN and the spatial linear model the same
way. Here no pretrained weights are fetched and training fits a two-core CPU, so the backbone is a
small CNN trained from scratch on 112x112 frames (a quarter of the paper's pixels); the values that
depart from the paper are marked "ours".
"""

from __future__ import annotations

from dataclasses import dataclass, field

from learning.configuration import ConfigFile


@dataclass
class ItrConfig(ConfigFile):
    """Every hyper-parameter of the backbone, the events, the R-GCN and the spatial model."""

    type: str = "itr"
    # Frames: resized (area) to this square (ours: the paper's 224 is four times the CPU cost).
    image_size: int = 112
    # Each segment is a clip of this many frames sampled evenly over it (the paper: 64).
    clip_frames: int = 64
    # The backbone: 3x3 convolutions with these output channels, batch norm and ReLU, the first with
    # stride 2, each but the last followed by 2x2 max pooling (ours: VGG-like, small enough for the
    # CPU); then the 1x1 bottleneck to B features, ReLU, the maximum over height and width (the
    # reduced activation map's row) and a linear layer to the sub-task.
    channels: list[int] = field(default_factory=lambda: [32, 64, 128, 128])
    bottleneck: int = 32  # B (the paper: 32)
    # Background subtraction (the paper subtracted the background): the backbone sees each frame
    # minus the episode's first frame, which shows the table before anything moved ("first_frame"),
    # beside the frame itself; "none" gives it the frame only (ours).
    background: str = "first_frame"
    # Training the backbone: Adam at the paper's 1e-3; each epoch visits every training clip with
    # this many of its frames drawn at random (ours: the CPU budget), in mini-batches of frames.
    learning_rate: float = 1e-3
    epochs: int = 12  # ours (the paper: 50)
    frames_per_clip: int = 16
    batch_size: int = 64
    # Augmentation (ours): a random shift of up to crop_pixels (a crop of the frame padded by
    # reflection) and colour jitter: brightness and contrast factors in [1 - j, 1 + j].
    crop_pixels: int = 8
    jitter: float = 0.2
    # Events: structuring elements of the closing and the opening, in frames (ours: 3 fills gaps of
    # one or two frames and removes blips of one or two frames, 0.2 s at the dataset's 10 fps).
    closing: int = 3
    opening: int = 3
    # The R-GCN: two RGCNConv layers over the 7 relation types, global add pooling, a linear layer.
    gcn_hidden: int = 64
    gcn_epochs: int = 50  # the paper's
    gcn_batch_size: int = 16  # graphs (ours)
    # The spatial model: a linear layer on the flattened reduced map (T x B), trained as the paper did.
    spatial_epochs: int = 50
    # Erasure ranking: a logit's drop is divided by max(|logit|, this), so that the sign of the drop
    # is kept when the logit is negative and a logit near zero does not blow the sum up (ours).
    ranking_floor: float = 1e-3
    # Held-out demonstrators: this share of them (at least one), chosen by split_seed.
    test_fraction: float = 0.25
    split_seed: int = 0
    seed: int = 0
    # Torch threads for the backbone, and for the graph stages (the R-GCN, the spatial model, the
    # rankings). The graph stages' operations are small: two threads on a machine whose cores are
    # busy spin against each other and run many times slower than one (ours).
    threads: int = 2
    graph_threads: int = 1

    def __post_init__(self) -> None:
        if self.image_size < 16 or self.clip_frames < 2 or self.bottleneck < 1 or not self.channels:
            raise ValueError("image_size >= 16, clip_frames >= 2, bottleneck >= 1 and channels are needed")
        if any(not isinstance(c, int) or isinstance(c, bool) or c < 1 for c in self.channels):
            raise ValueError(f"channels must be positive integers, got {self.channels!r}")
        if self.background not in ("first_frame", "none"):
            raise ValueError(f"background must be 'first_frame' or 'none', got {self.background!r}")
        if min(self.epochs, self.frames_per_clip, self.batch_size, self.gcn_epochs, self.gcn_batch_size,
               self.spatial_epochs, self.closing, self.opening, self.threads, self.graph_threads) < 1:
            raise ValueError("epochs, batch sizes, closing, opening and threads must be at least 1")
        if not 0 < self.test_fraction < 1:
            raise ValueError(f"test_fraction must be in (0, 1), got {self.test_fraction}")

    @property
    def input_channels(self) -> int:
        return 6 if self.background == "first_frame" else 3
