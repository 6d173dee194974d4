"""The tea's temporally grounded features (the MSS paper, section III-A): a backbone trained here, ITR
graphs of its reduced activation maps, a relational GCN on them, and two feature rankings.

The pipeline, as :func:`train_features` runs it on the training demonstrators' segments:

1. **Backbone** (:class:`Backbone`): a CNN trained from scratch to tell each frame's sub-task (its
   segment's label), on clips of ``clip_frames`` frames sampled evenly per segment, with random
   shifts and colour jitter; a 1x1 bottleneck convolution to B features, then the maximum over
   height and width and a linear layer. The held-out demonstrators' clip accuracy is that of the
   per-frame logits averaged over the clip.
2. **Reduced activation maps**: the bottleneck's maxima over height and width, ``(T, B)`` per clip.
3. **Events** and 4. the **ITR graph**: :mod:`learning.perception.itr_graph`, with each feature's
   threshold the mean of its expression over the training clips.
5. **The R-GCN** (:class:`ItrGcn`): torch-geometric's ``RGCNConv`` over the seven relation types
   (``num_relations=7``), two layers, global add pooling, a linear layer to the sub-task. A node's
   input is its feature, one-hot, and that one-hot scaled by the event's peak over the feature's
   threshold (the paper's node ``<t_s, t_e, f, f_max>``: its times live in the edges).
6. **Erasure ranking** (the paper's equation 1): for each feature f and class c,
   ``R(f, c) = sum over the class's training segments of (V - V_-f) / max(|V|, floor)``, where V is
   the class's logit on the segment's graph and ``V_-f`` the logit on the same graph with every
   event of f and all its edges removed (the pruned graph is the one evaluated: the authors' code
   discarded it, so every importance came out 0). Dividing by ``|V|`` rather than V keeps the sign
   of the drop when V is negative (a removal that lowers the logit always counts as important),
   and the floor keeps a logit near 0 from dominating the sum.
7. **Spatial ranking**, the paper's comparison: a linear model on the flattened reduced maps (no
   relations), each feature's column zeroed in turn, ranked by the same formula.

A feature's overall score is the sum over classes of its mean normalised drop on that class's
segments; the overall ranking sorts by it. The folder (``MODEL/features``) holds ``config.json``
(:class:`~learning.perception.configuration_itr.ItrConfig`), the three networks' state dicts
(``backbone.pt``, ``gcn.pt``, ``spatial.pt``, loaded with ``torch.load(weights_only=True)``),
``features.json`` (labels, thresholds, both rankings, the split and the metrics) and two pictures:
``activation_map.png`` (the paper's Fig. 2 for one held-out demonstration) and ``rankings.png``.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from formats.atomic import write_json_atomic
from formats.dataset import Episode
from formats.errors import DatasetError, ModelError
from formats.jsonfile import read_json_object
from learning.demonstrations import split_groups, split_key
from learning.perception.configuration_itr import ItrConfig
from learning.perception.itr_graph import RELATION_TYPES, Events, ItrGraph, extract_events, feature_thresholds, graph_of
from learning.threads import torch_threads

FORMAT = "tlfd-itr-features"
VERSION = 1
NETWORKS = ("backbone", "gcn", "spatial")


# ---------------------------------------------------------------------------------------------- data

def demonstrator_of(episode: Episode) -> str:
    """Who an episode's demonstration is held out with: its demonstrator where ``meta.json`` names one
    (``demonstrator.demonstrator_id``), else its split group (:func:`learning.demonstrations.split_key`: the
    participant, or the episode itself)."""
    person = episode.meta.get("demonstrator")
    ident = person.get("demonstrator_id") if isinstance(person, dict) else person
    return ident if isinstance(ident, str) else split_key(episode)


def split_demonstrators(episodes: Sequence[Episode], fraction: float, seed: int) -> tuple[list[str], list[str]]:
    """(training, held-out) demonstrators: :func:`learning.demonstrations.split_groups` over their ids."""
    people = sorted({demonstrator_of(e) for e in episodes})
    if len(people) < 2:
        raise DatasetError(f"the features hold out demonstrators, and the dataset has {len(people)} "
                           "(it needs demonstrations by 2 or more)")
    return split_groups(people, fraction, seed)


def read_frames(episode: Episode, size: int) -> np.ndarray:
    """An episode's video frames, resized (area) to ``size`` x ``size``: uint8 ``(N, size, size, 3)``."""
    import av
    import cv2

    video = episode.meta.get("video")
    if not isinstance(video, str):
        raise DatasetError(f"{episode.path / 'meta.json'}: the features need the episode's video (field 'video')")
    frames = []
    with av.open(str(episode.path / video)) as container:
        for frame in container.decode(video=0):
            image = frame.to_ndarray(format="rgb24")
            if image.shape[:2] != (size, size):
                image = cv2.resize(image, (size, size), interpolation=cv2.INTER_AREA)
            frames.append(image)
    if not frames:
        raise DatasetError(f"{episode.path / video}: no frames")
    return np.stack(frames)


def clip_indices(start: int, end: int, count: int) -> np.ndarray:
    """``count`` frame indices spread evenly over ``[start, end)`` (repeated when the range is shorter)."""
    if end <= start:
        raise ValueError(f"empty frame range [{start}, {end})")
    return np.linspace(start, end - 1, count).round().astype(np.int64)


@dataclass
class Clips:
    """Every segment of some episodes as a clip: frames, the episode's first frame, the label."""

    frames: np.ndarray  # (n, T, S, S, 3) uint8
    background: np.ndarray  # (n, S, S, 3) uint8: the first frame of the clip's episode
    labels: np.ndarray  # (n,) int: index into the labels
    episodes: np.ndarray  # (n,) int: the episode's index in the dataset

    def __len__(self) -> int:
        return len(self.labels)


def episode_clips(episode: Episode, labels: Sequence[str], config: ItrConfig,
                  frames: np.ndarray | None = None) -> Clips:
    """The clips of one episode's segments."""
    frames = read_frames(episode, config.image_size) if frames is None else frames
    clips, classes = [], []
    for segment in episode.segments:
        if segment.label not in labels:
            continue
        end = min(segment.end_frame, len(frames))
        if end <= segment.start_frame:
            raise DatasetError(f"{episode.path}: segment {segment.label} has no frames in the video")
        clips.append(frames[clip_indices(segment.start_frame, end, config.clip_frames)])
        classes.append(labels.index(segment.label))
    n = len(clips)
    return Clips(np.stack(clips) if clips else np.zeros((0, config.clip_frames) + frames.shape[1:], np.uint8),
                 np.repeat(frames[:1], n, axis=0), np.array(classes, dtype=np.int64),
                 np.full(n, episode.index, dtype=np.int64))


def concatenate(parts: Sequence[Clips]) -> Clips:
    return Clips(*(np.concatenate([getattr(p, name) for p in parts])
                   for name in ("frames", "background", "labels", "episodes")))


# ----------------------------------------------------------------------------------------- networks

def _torch():
    import torch

    return torch


def build_backbone(config: ItrConfig, classes: int):
    """The backbone (see the module's docstring)."""
    from torch import nn

    class Backbone(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            layers: list[nn.Module] = []
            channels = config.input_channels
            for k, width in enumerate(config.channels):
                layers += [nn.Conv2d(channels, width, 3, stride=2 if k == 0 else 1, padding=1),
                           nn.BatchNorm2d(width), nn.ReLU(inplace=True)]
                if k < len(config.channels) - 1:
                    layers.append(nn.MaxPool2d(2))
                channels = width
            self.body = nn.Sequential(*layers)
            self.bottleneck = nn.Sequential(nn.Conv2d(channels, config.bottleneck, 1), nn.ReLU())
            self.head = nn.Linear(config.bottleneck, classes)

        def reduced(self, x):
            """The reduced activation map's rows: the bottleneck's maxima over height and width, (N, B)."""
            return self.bottleneck(self.body(x)).amax(dim=(2, 3))

        def forward(self, x):
            return self.head(self.reduced(x))

    return Backbone()


def build_gcn(config: ItrConfig, classes: int):
    """The relational GCN on ITR graphs (see the module's docstring)."""
    from torch import nn
    from torch_geometric.nn import RGCNConv, global_add_pool

    class ItrGcn(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.conv1 = RGCNConv(2 * config.bottleneck, config.gcn_hidden, num_relations=len(RELATION_TYPES))
            self.conv2 = RGCNConv(config.gcn_hidden, config.gcn_hidden, num_relations=len(RELATION_TYPES))
            self.head = nn.Linear(config.gcn_hidden, classes)

        def forward(self, x, edge_index, edge_type, batch, graphs: int):
            h = self.conv1(x, edge_index, edge_type).relu()
            h = self.conv2(h, edge_index, edge_type).relu()
            return self.head(global_add_pool(h, batch, size=graphs))

    return ItrGcn()


def build_spatial(config: ItrConfig, classes: int):
    """The spatial comparison: one linear layer on the flattened reduced map (T x B)."""
    from torch import nn

    return nn.Linear(config.clip_frames * config.bottleneck, classes)


def backbone_input(frames: np.ndarray, background: np.ndarray, config: ItrConfig):
    """The backbone's input: ``(N, C, S, S)`` floats from uint8 frames ``(N, S, S, 3)`` and their
    episodes' first frames: the frame centred at 0, and with ``background="first_frame"`` the frame
    minus its first frame."""
    torch = _torch()
    x = torch.from_numpy(np.ascontiguousarray(frames)).permute(0, 3, 1, 2).float() / 255.0
    if config.background == "none":
        return x - 0.5
    b = torch.from_numpy(np.ascontiguousarray(background)).permute(0, 3, 1, 2).float() / 255.0
    return torch.cat([x - 0.5, x - b], dim=1)


def augment(frames: np.ndarray, background: np.ndarray, config: ItrConfig, rng: np.random.Generator):
    """Random shifts (the same for a frame and its background) and colour jitter (the same lighting
    for both: a brightness and a contrast factor per sample)."""
    n, size = len(frames), frames.shape[1]
    pad = config.crop_pixels
    both = np.concatenate([frames, background], axis=3).astype(np.float32)
    if pad > 0:
        padded = np.pad(both, ((0, 0), (pad, pad), (pad, pad), (0, 0)), mode="reflect")
        offsets = rng.integers(0, 2 * pad + 1, size=(n, 2))
        both = np.stack([padded[k, dy:dy + size, dx:dx + size] for k, (dy, dx) in enumerate(offsets)])
    if config.jitter > 0:
        brightness = rng.uniform(1 - config.jitter, 1 + config.jitter, size=(n, 1, 1, 1))
        contrast = rng.uniform(1 - config.jitter, 1 + config.jitter, size=(n, 1, 1, 1))
        mean = both[..., :3].mean(axis=(1, 2, 3), keepdims=True)
        both = ((both - mean) * contrast + mean) * brightness
    both = np.clip(both, 0, 255).astype(np.uint8)
    return both[..., :3], both[..., 3:]


# ----------------------------------------------------------------------------------------- training

def _progress(iterable, desc: str, enabled: bool, **kwargs):
    from tqdm import tqdm

    return tqdm(iterable, desc=desc, disable=not enabled, **kwargs)


def _training_start(build: Callable, config: ItrConfig, classes: int, stream: int):
    """A fresh network of ``build`` from the seeded torch generator, its Adam and cross-entropy, and the
    numpy generator of its training draws (``config.seed + stream``: one stream per network)."""
    torch = _torch()
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed + stream)
    network = build(config, classes)
    return network, torch.optim.Adam(network.parameters(), lr=config.learning_rate), torch.nn.CrossEntropyLoss(), rng


def train_backbone(train: Clips, config: ItrConfig, classes: int, progress: bool = True):
    """Train the backbone on the training clips' frames; returns the network and its loss per epoch."""
    torch = _torch()
    network, optimiser, loss_fn, rng = _training_start(build_backbone, config, classes, 0)
    losses = []
    bar = _progress(range(config.epochs), "features: backbone", progress, unit="epoch")
    for _ in bar:
        network.train()
        picks = np.stack([rng.choice(config.clip_frames, size=config.frames_per_clip,
                                     replace=config.frames_per_clip > config.clip_frames)
                          for _ in range(len(train))])
        pairs = np.stack([np.repeat(np.arange(len(train)), config.frames_per_clip), picks.ravel()], axis=1)
        pairs = pairs[rng.permutation(len(pairs))]
        total, count = 0.0, 0
        for first in range(0, len(pairs), config.batch_size):
            chunk = pairs[first:first + config.batch_size]
            frames, background = augment(train.frames[chunk[:, 0], chunk[:, 1]], train.background[chunk[:, 0]],
                                         config, rng)
            logits = network(backbone_input(frames, background, config))
            loss = loss_fn(logits, torch.from_numpy(train.labels[chunk[:, 0]]))
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += loss.item() * len(chunk)
            count += len(chunk)
        losses.append(total / count)
        bar.set_postfix(loss=f"{losses[-1]:.3f}")
    network.eval()
    return network, losses


def frame_outputs(network, frames: np.ndarray, background: np.ndarray, config: ItrConfig,
                  batch: int = 256) -> tuple[np.ndarray, np.ndarray]:
    """The backbone's (reduced map rows, logits) of frames ``(N, S, S, 3)``, in eval mode."""
    torch = _torch()
    rows, logits = [], []
    with torch.no_grad():
        for first in range(0, len(frames), batch):
            x = backbone_input(frames[first:first + batch], background[first:first + batch], config)
            reduced = network.reduced(x)
            rows.append(reduced.numpy())
            logits.append(network.head(reduced).numpy())
    if not rows:
        return np.zeros((0, config.bottleneck), np.float32), np.zeros((0, network.head.out_features), np.float32)
    return np.concatenate(rows), np.concatenate(logits)


def clip_maps(network, clips: Clips, config: ItrConfig, progress: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Every clip's reduced activation map ``(n, T, B)`` and the backbone's clip logits (frame logits averaged)."""
    maps, logits = [], []
    for k in _progress(range(len(clips)), "features: activation maps", progress, unit="clip"):
        background = np.repeat(clips.background[k:k + 1], config.clip_frames, axis=0)
        rows, frame_logits = frame_outputs(network, clips.frames[k], background, config)
        maps.append(rows)
        logits.append(frame_logits.mean(axis=0))
    return np.stack(maps), np.stack(logits)


def node_features(events: Events, thresholds: np.ndarray, features: int) -> np.ndarray:
    """A node's input: its feature one-hot, and that one-hot scaled by peak / threshold."""
    x = np.zeros((len(events), 2 * features), dtype=np.float32)
    rows = np.arange(len(events))
    x[rows, events.feature] = events.peak / np.maximum(thresholds[events.feature], 1e-6)
    x[rows, features + events.feature] = 1.0
    return x


def batch_graphs(graphs: Sequence[ItrGraph], thresholds: np.ndarray, features: int):
    """One torch-geometric batch of ITR graphs: (x, edge_index, edge_type, batch)."""
    torch = _torch()
    xs, edges, types, owners, offset = [], [], [], [], 0
    for k, graph in enumerate(graphs):
        xs.append(node_features(graph.events, thresholds, features))
        edges.append(np.stack([graph.source, graph.target]) + offset)
        types.append(graph.relation)
        owners.append(np.full(len(graph.events), k, dtype=np.int64))
        offset += len(graph.events)
    return (torch.from_numpy(np.concatenate(xs)), torch.from_numpy(np.concatenate(edges, axis=1)),
            torch.from_numpy(np.concatenate(types)), torch.from_numpy(np.concatenate(owners)))


def gcn_logits(network, graphs: Sequence[ItrGraph], thresholds: np.ndarray, features: int,
               batch: int = 64) -> np.ndarray:
    torch = _torch()
    out = []
    with torch.no_grad():
        for first in range(0, len(graphs), batch):
            chunk = graphs[first:first + batch]
            out.append(network(*batch_graphs(chunk, thresholds, features), graphs=len(chunk)).numpy())
    return np.concatenate(out)


def train_gcn(graphs: Sequence[ItrGraph], labels: np.ndarray, thresholds: np.ndarray, config: ItrConfig,
              classes: int, progress: bool = True):
    torch = _torch()
    network, optimiser, loss_fn, rng = _training_start(build_gcn, config, classes, 1)
    losses = []
    bar = _progress(range(config.gcn_epochs), "features: R-GCN", progress, unit="epoch")
    for _ in bar:
        network.train()
        order = rng.permutation(len(graphs))
        total = 0.0
        for first in range(0, len(order), config.gcn_batch_size):
            chunk = order[first:first + config.gcn_batch_size]
            logits = network(*batch_graphs([graphs[i] for i in chunk], thresholds, config.bottleneck),
                             graphs=len(chunk))
            loss = loss_fn(logits, torch.from_numpy(labels[chunk]))
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += loss.item() * len(chunk)
        losses.append(total / len(order))
        bar.set_postfix(loss=f"{losses[-1]:.3f}")
    network.eval()
    return network, losses


def spatial_input(maps: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    """The spatial model's input: the reduced maps over the thresholds, flattened (n, T * B)."""
    return (maps / np.maximum(thresholds, 1e-6)).reshape(len(maps), -1).astype(np.float32)


def train_spatial(maps: np.ndarray, labels: np.ndarray, thresholds: np.ndarray, config: ItrConfig,
                  classes: int, progress: bool = True):
    torch = _torch()
    network, optimiser, loss_fn, rng = _training_start(build_spatial, config, classes, 2)
    inputs = torch.from_numpy(spatial_input(maps, thresholds))
    targets = torch.from_numpy(labels)
    for _ in _progress(range(config.spatial_epochs), "features: spatial model", progress, unit="epoch"):
        order = torch.from_numpy(rng.permutation(len(labels)))
        for first in range(0, len(order), config.gcn_batch_size):
            chunk = order[first:first + config.gcn_batch_size]
            loss = loss_fn(network(inputs[chunk]), targets[chunk])
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
    network.eval()
    return network


def spatial_logits(network, maps: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    torch = _torch()
    with torch.no_grad():
        return network(torch.from_numpy(spatial_input(maps, thresholds))).numpy()


# ----------------------------------------------------------------------------------------- rankings

def erasure_scores(logits: Callable[[int | None], np.ndarray], labels: np.ndarray, features: int,
                   classes: int, floor: float) -> np.ndarray:
    """Equation 1 for every (feature, class): ``R[f, c]``, the sum over the class's examples of the
    normalised drop of its logit when feature f is erased. ``logits(None)`` gives every example's
    logits intact, ``logits(f)`` with f erased ((n, classes) each)."""
    intact = logits(None)
    rows = np.arange(len(labels))
    own = intact[rows, labels]
    scale = np.maximum(np.abs(own), floor)
    scores = np.zeros((features, classes))
    for f in range(features):
        drop = (own - logits(f)[rows, labels]) / scale
        scores[f] = np.bincount(labels, weights=drop, minlength=classes)
    return scores


def temporal_scores(classify: Callable[[Sequence[ItrGraph]], np.ndarray], graphs: Sequence[ItrGraph],
                    labels: np.ndarray, features: int, classes: int, floor: float) -> np.ndarray:
    """Erasure ranking's R(f, c) for a graph classifier: each feature's nodes and their edges removed
    from every graph, the pruned graphs classified again."""
    return erasure_scores(lambda f: classify(graphs if f is None else [erase(g, [f]) for g in graphs]),
                          labels, features, classes, floor)


def map_scores(classify: Callable[[np.ndarray], np.ndarray], maps: np.ndarray, labels: np.ndarray,
               classes: int, floor: float) -> np.ndarray:
    """The same for a classifier of reduced maps ``(n, T, B)``: each feature's column zeroed in turn."""
    features = maps.shape[-1]

    def erased(f: int | None) -> np.ndarray:
        return classify(maps if f is None else np.where(np.arange(features) == f, 0.0, maps))

    return erasure_scores(erased, labels, features, classes, floor)


def ranking(scores: np.ndarray, labels: np.ndarray, classes: Sequence[str]) -> dict[str, Any]:
    """A ranking's JSON: per class, features by R(f, c); overall, by the sum over classes of the mean
    normalised drop on the class's examples."""
    counts = np.maximum(np.bincount(labels, minlength=len(classes)), 1)
    overall = (scores / counts[None, :]).sum(axis=1)
    order = sorted(range(len(overall)), key=lambda f: (-overall[f], f))
    return {
        "overall": order,
        "overall_scores": [float(overall[f]) for f in order],
        "per_class": {name: sorted(range(len(scores)), key=lambda f, c=c: (-scores[f, c], f))
                      for c, name in enumerate(classes)},
        "scores": [[float(v) for v in row] for row in scores],
    }


def shared_top(first: Sequence[int], second: Sequence[int], sizes: Sequence[int] = (5, 10, 20, 30)) -> dict[str, int]:
    """How many features the two rankings' top N share, for each N."""
    return {str(n): len(set(first[:n]) & set(second[:n])) for n in sizes if n <= min(len(first), len(second))}


def erase(graph: ItrGraph, features: Sequence[int]) -> ItrGraph:
    """The graph less every node of ``features`` and every edge that touches one."""
    return graph_of(graph.events.without(features))


# ------------------------------------------------------------------------------------------- model

class FeatureModel:
    """A trained feature module: backbone, thresholds, R-GCN, spatial model, rankings."""

    def __init__(self, config: ItrConfig, labels: Sequence[str], backbone, gcn, spatial, thresholds: np.ndarray,
                 record: dict[str, Any]) -> None:
        self.config = config
        self.labels = tuple(labels)
        self.backbone, self.gcn, self.spatial = backbone, gcn, spatial
        self.thresholds = np.asarray(thresholds, dtype=np.float64)
        self.record = record

    # What the policy of the next stage reads: reduced maps and ITR graphs of frames seen so far.
    def reduced_map(self, frames: np.ndarray, first_frame: np.ndarray) -> np.ndarray:
        """The reduced activation map ``(T, B)`` of uint8 frames ``(T, S, S, 3)`` at the model's size,
        with the episode's first frame as background."""
        rows, _ = frame_outputs(self.backbone, frames, np.repeat(first_frame[None], len(frames), axis=0),
                                self.config)
        return rows

    def clip_state(self, frames: np.ndarray, first_frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Of a clip of frames: each feature's maximum over the clip divided by its threshold ``(B,)``,
        and the R-GCN's sub-task probabilities of the clip's ITR graph ``(labels,)``: what the clip
        shows being done (zeros when no feature fired, a graph without nodes).

        The R-GCN, not the backbone's frame-by-frame head, says what a clip shows: a frame of add_sugar
        (the spoon over the cup) looks like one of stir, so the backbone's mean over an add_sugar
        clip gives stir much of its weight; the graph of the whole clip, its events and their
        intervals' relations, tells the two apart (``features.json``'s ``clip_accuracy`` holds both
        networks' accuracies on the held-out clips)."""
        rows, _ = frame_outputs(self.backbone, frames, np.repeat(first_frame[None], len(frames), axis=0),
                                self.config)
        graph = self.graph(rows)
        shown = np.zeros(len(self.labels))
        if len(graph.events):
            logits = self.classify_graphs([graph])[0]
            shown = np.exp(logits - logits.max())
            shown /= shown.sum()
        return rows.max(axis=0) / np.maximum(self.thresholds, 1e-6), shown

    def graph(self, reduced: np.ndarray) -> ItrGraph:
        config = self.config
        return graph_of(extract_events(reduced, self.thresholds, config.closing, config.opening))

    def classify_graphs(self, graphs: Sequence[ItrGraph]) -> np.ndarray:
        return gcn_logits(self.gcn, graphs, self.thresholds, self.config.bottleneck)

    def save(self, folder: Path) -> Path:
        torch = _torch()
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        for name, network in zip(NETWORKS, (self.backbone, self.gcn, self.spatial)):
            tmp = folder / f".{name}.pt.tmp-{os.getpid()}"
            torch.save(network.state_dict(), tmp)
            os.replace(tmp, folder / f"{name}.pt")
        self.config.save(folder / "config.json")
        write_json_atomic(folder / "features.json", {
            "format": FORMAT, "version": VERSION, "labels": list(self.labels),
            "thresholds": [float(t) for t in self.thresholds], **self.record})
        return folder

    @classmethod
    def load(cls, folder: Path) -> "FeatureModel":
        torch = _torch()
        folder = Path(folder)
        record = read_json_object(folder / "features.json", ModelError, hint="train with `tlfd train tea --features`")
        if record.get("format") != FORMAT or record.get("version") != VERSION:
            raise ModelError(f"{folder / 'features.json'}: not a {FORMAT} version {VERSION} file")
        labels, thresholds = record.get("labels"), record.get("thresholds")
        config = ItrConfig.load(folder / "config.json")
        if not (isinstance(labels, list) and labels and all(isinstance(x, str) for x in labels)):
            raise ModelError(f"{folder / 'features.json'}: field 'labels' must be a list of sub-task names")
        if not (isinstance(thresholds, list) and len(thresholds) == config.bottleneck
                and all(isinstance(t, (int, float)) and not isinstance(t, bool) and math.isfinite(t)
                        for t in thresholds)):
            raise ModelError(f"{folder / 'features.json'}: field 'thresholds' must be {config.bottleneck} numbers")
        networks = []
        for name, build in zip(NETWORKS, (build_backbone, build_gcn, build_spatial)):
            network = build(config, len(labels))
            path = folder / f"{name}.pt"
            try:
                network.load_state_dict(torch.load(path, weights_only=True))
            except FileNotFoundError:
                raise ModelError(f"{path}: missing") from None
            except (RuntimeError, ValueError, OSError, EOFError) as error:
                raise ModelError(f"{path}: not the {name} of this configuration "
                                 f"({str(error).splitlines()[0]})") from None
            network.eval()
            networks.append(network)
        rest = {k: v for k, v in record.items() if k not in ("format", "version", "labels", "thresholds")}
        return cls(config, labels, *networks, np.array(thresholds), rest)


def _accuracy(logits: np.ndarray, labels: np.ndarray) -> float | None:
    return float((logits.argmax(axis=1) == labels).mean()) if len(labels) else None


def train_features(episodes: Sequence[Episode], labels: Sequence[str], config: ItrConfig | None = None,
                   report: Callable[[str], None] | None = None, progress: bool = True,
                   pictures: Path | None = None) -> FeatureModel:
    """Train the whole feature module on the training demonstrators of ``episodes`` (successful
    demonstrations only); the held-out demonstrators give the clip accuracies. With ``pictures``,
    the two PNGs are drawn into that folder (when matplotlib is installed)."""
    config = config or ItrConfig()
    with torch_threads(config.threads):  # the caller's count again afterwards
        return _train_features(episodes, labels, config, report, progress, pictures)


def _train_features(episodes: Sequence[Episode], labels: Sequence[str], config: ItrConfig,
                    report: Callable[[str], None] | None, progress: bool, pictures: Path | None) -> FeatureModel:
    torch = _torch()
    started = time.perf_counter()
    say = report or (lambda line: None)
    episodes = [e for e in episodes if e.success]
    train_people, test_people = split_demonstrators(episodes, config.test_fraction, config.split_seed)
    train_eps = [e for e in episodes if demonstrator_of(e) in set(train_people)]
    test_eps = [e for e in episodes if demonstrator_of(e) in set(test_people)]
    say(f"features: {len(train_eps)} demonstrations of {', '.join(train_people)} for training; "
        f"{len(test_eps)} of {', '.join(test_people)} held out")
    timings: dict[str, float] = {}

    mark = time.perf_counter()
    # The demonstration drawn in activation_map.png: the first held-out one, kept from the decoding.
    example = test_eps[0] if test_eps else train_eps[0]
    parts, example_frames = [], None
    for episode in _progress(train_eps + test_eps, "features: decoding", progress, unit="episode"):
        frames = read_frames(episode, config.image_size)
        if episode is example and pictures is not None:
            example_frames = frames
        parts.append(episode_clips(episode, labels, config, frames))
    train_clips = concatenate(parts[:len(train_eps)])
    test_clips = concatenate(parts[len(train_eps):])
    timings["decode_s"] = time.perf_counter() - mark

    mark = time.perf_counter()
    backbone, backbone_losses = train_backbone(train_clips, config, len(labels), progress)
    timings["backbone_s"] = time.perf_counter() - mark

    mark = time.perf_counter()
    train_maps, train_backbone_logits = clip_maps(backbone, train_clips, config)
    test_maps, test_backbone_logits = clip_maps(backbone, test_clips, config)
    thresholds = feature_thresholds(train_maps)
    train_graphs = [graph_of(extract_events(m, thresholds, config.closing, config.opening)) for m in train_maps]
    test_graphs = [graph_of(extract_events(m, thresholds, config.closing, config.opening)) for m in test_maps]
    timings["maps_and_graphs_s"] = time.perf_counter() - mark

    mark = time.perf_counter()
    torch.set_num_threads(config.graph_threads)
    gcn, gcn_losses = train_gcn(train_graphs, train_clips.labels, thresholds, config, len(labels), progress)
    spatial = train_spatial(train_maps, train_clips.labels, thresholds, config, len(labels), progress)
    timings["gcn_and_spatial_s"] = time.perf_counter() - mark

    mark = time.perf_counter()
    B = config.bottleneck
    temporal = temporal_scores(lambda graphs: gcn_logits(gcn, graphs, thresholds, B), train_graphs,
                               train_clips.labels, B, len(labels), config.ranking_floor)
    spatial_scores = map_scores(lambda maps: spatial_logits(spatial, maps, thresholds), train_maps,
                                train_clips.labels, len(labels), config.ranking_floor)
    timings["rankings_s"] = time.perf_counter() - mark
    temporal_ranking = ranking(temporal, train_clips.labels, labels)
    spatial_ranking = ranking(spatial_scores, train_clips.labels, labels)

    test_gcn_logits = gcn_logits(gcn, test_graphs, thresholds, B) if test_graphs else np.zeros((0, len(labels)))
    metrics = {
        "clip_accuracy": {
            "backbone": {"train": _accuracy(train_backbone_logits, train_clips.labels),
                         "test": _accuracy(test_backbone_logits, test_clips.labels)},
            "rgcn": {"train": _accuracy(gcn_logits(gcn, train_graphs, thresholds, B), train_clips.labels),
                     "test": _accuracy(test_gcn_logits, test_clips.labels)},
            "spatial": {"train": _accuracy(spatial_logits(spatial, train_maps, thresholds), train_clips.labels),
                        "test": _accuracy(spatial_logits(spatial, test_maps, thresholds), test_clips.labels)},
            "chance": 1.0 / len(labels),
        },
        "clips": {"train": len(train_clips), "test": len(test_clips)},
        "events_per_clip": float(np.mean([len(g.events) for g in train_graphs])),
        "edges_per_clip": float(np.mean([len(g.relation) for g in train_graphs])),
        "losses": {"backbone": backbone_losses, "rgcn": gcn_losses},
        "shared_top": shared_top(temporal_ranking["overall"], spatial_ranking["overall"]),
        "timings_s": {k: round(v, 2) for k, v in timings.items()},
    }
    record = {
        "split": {"by": "demonstrator", "train": train_people, "test": test_people,
                  "train_episodes": [e.index for e in train_eps], "test_episodes": [e.index for e in test_eps]},
        "rankings": {"temporal": temporal_ranking, "spatial": spatial_ranking},
        "metrics": metrics,
    }
    model = FeatureModel(config, labels, backbone, gcn, spatial, thresholds, record)
    acc = metrics["clip_accuracy"]
    say(f"features: clip accuracy on the held-out demonstrators: backbone {_pct(acc['backbone']['test'])}, "
        f"R-GCN {_pct(acc['rgcn']['test'])}, spatial linear {_pct(acc['spatial']['test'])} "
        f"(chance {_pct(acc['chance'])})")
    say(f"features: top temporal features {temporal_ranking['overall'][:10]}, top spatial "
        f"{spatial_ranking['overall'][:10]}; shared in the top N: {metrics['shared_top']}")
    torch.set_num_threads(config.threads)
    if pictures is not None:
        frames = example_frames
        rows, _ = frame_outputs(backbone, frames, np.repeat(frames[:1], len(frames), axis=0), config)
        from learning.perception.itr_plots import draw_activation_map, draw_rankings

        drawn = [draw_activation_map(pictures / "activation_map.png", rows, thresholds, config, example, labels),
                 draw_rankings(pictures / "rankings.png", temporal_ranking, spatial_ranking)]
        record["pictures"] = {"activation_map": None if drawn[0] is None else "activation_map.png",
                              "rankings": None if drawn[1] is None else "rankings.png",
                              "example_episode": example.index}
    metrics["timings_s"]["total_s"] = round(time.perf_counter() - started, 2)
    return model


def _pct(value: float | None) -> str:
    return "n/a" if value is None else f"{100 * value:.1f}%"
