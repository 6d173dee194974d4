"""TR-LfD's spatial reasoning layer: an optical-flow classifier and an audio classifier of windows, fused.

Each network reads one window (:mod:`learning.perception.features`): a small CNN per time step
(a flow image, or a 128 x 8 slice of the mel spectrogram), an LSTM over the window, a fully
connected layer to ROBOT, HUMAN, NULL. Trained on the windows of a dataset's training
participants, labelled by :func:`learning.perception.labels.window_class` from the segments;
validated on participants held out of that training. The fusion is TR-LfD's rule (the video's
HUMAN where the audio says NULL, else the audio's class) or a small learned one (a logistic
regression over both networks' probabilities), whichever is more accurate on the validation
windows; ``perception.json`` says which.

On disk (a ``perception/`` folder inside the model folder): ``perception.json`` (configuration,
input normalisation, fusion, validation metrics), ``video.pt`` and ``audio.pt`` (state dicts,
loaded with ``torch.load(weights_only=True)``).
"""

from __future__ import annotations

import wave
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from formats.atomic import write_json_atomic
from formats.errors import DatasetError, ModelError
from formats.jsonfile import read_json_object
from learning.demonstrations import Episode
from learning.perception.configuration_srl import SrlConfig
from learning.perception.features import FlowCache, window_flow, window_spectrogram
from learning.observations import OBSERVATION_CLASSES
from learning.perception.labels import window_class
from learning.perception.observer import Observer
from learning.perception.window import PerceptionWindow
from learning.threads import torch_threads

FORMAT = "tlfd-srl"
VERSION = 1
HUMAN, NULL = OBSERVATION_CLASSES.index("HUMAN"), OBSERVATION_CLASSES.index("NULL")


def _networks(config: SrlConfig):
    """The two classifiers (torch modules), built from the configuration."""
    import torch
    from torch import nn

    class WindowClassifier(nn.Module):
        """A CNN over each time step's image, an LSTM over the steps, a linear layer to three classes."""

        def __init__(self, channels: int, cnn: nn.Module, flat: int):
            super().__init__()
            self.cnn = cnn
            self.project = nn.Linear(flat, config.cnn_features)
            self.lstm = nn.LSTM(config.cnn_features, config.lstm_hidden, batch_first=True)
            self.head = nn.Linear(config.lstm_hidden, len(OBSERVATION_CLASSES))
            self.channels = channels

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            batch, steps = x.shape[:2]
            features = self.cnn(x.flatten(0, 1)).flatten(1)
            features = torch.relu(self.project(features)).view(batch, steps, -1)
            out, _ = self.lstm(features)
            return self.head(out[:, -1])

    video = WindowClassifier(2, nn.Sequential(
        nn.Conv2d(2, 16, 5, stride=2, padding=2), nn.ReLU(),
        nn.Conv2d(16, 32, 5, stride=2, padding=2), nn.ReLU(),
        nn.Conv2d(32, 32, 3, stride=2, padding=1), nn.ReLU(),
        nn.AdaptiveAvgPool2d(4)), 32 * 16)
    audio = WindowClassifier(1, nn.Sequential(
        nn.Conv2d(1, 16, (5, 3), padding=(2, 1)), nn.ReLU(), nn.MaxPool2d((2, 1)),
        nn.Conv2d(16, 32, (5, 3), padding=(2, 1)), nn.ReLU(), nn.MaxPool2d((2, 2)),
        nn.AdaptiveAvgPool2d((8, 1))), 32 * 8)
    return video, audio


@dataclass
class WindowSet:
    """The windows of some episodes: flow (N, T-1, 2, S, S), spectrogram (N, T, 1, M, C), labels (N,)."""

    flow: np.ndarray
    spectrogram: np.ndarray
    labels: np.ndarray
    episodes: np.ndarray  # the episode index of each window
    # The audio network's target: the window's class, except that a human window of a response
    # nobody can hear (a gesture without speech) is NULL: sound cannot tell a silent wave from
    # silence, and training the audio on those windows teaches it to hedge on every quiet one.
    audio_labels: np.ndarray | None = None


def read_episode_media(episode: Episode) -> tuple[np.ndarray, np.ndarray, int]:
    """An episode's RGB frames (N, H, W, 3), its sound (float32 in [-1, 1]) and the sound's rate."""
    import av

    video, audio = episode.meta.get("video"), episode.meta.get("audio")
    if not isinstance(video, str) or not isinstance(audio, dict):
        raise DatasetError(f"{episode.path / 'meta.json'}: learned perception needs the episode's video and audio")
    with av.open(str(episode.path / video)) as container:
        frames = np.stack([frame.to_ndarray(format="rgb24") for frame in container.decode(video=0)])
    with wave.open(str(episode.path / audio["file"]), "rb") as wav:
        rate = wav.getframerate()
        sound = np.frombuffer(wav.readframes(wav.getnframes()), "<i2").astype(np.float32) / 32767.0
    return frames, sound, rate


def episode_windows(episode: Episode, fps: float, config: SrlConfig,
                    media: tuple[np.ndarray, np.ndarray, int] | None = None) -> WindowSet:
    """Every window of a recorded episode (as :func:`learning.evaluate.replay_session` cuts them)
    with its features and its class by the labelling rule."""
    frames, sound, rate = media if media is not None else read_episode_media(episode)
    spec = config.features
    flows = window_flow(frames, spec.size)  # flows[k - 1]: from frame k - 1 to frame k
    segments = [(s.actor, s.start_s, s.end_s) for s in episode.segments]
    per_window = int(round(config.window_frames / fps * rate))
    heard = audible_response(episode)
    flow_windows, spectrograms, labels, audio_labels = [], [], [], []
    for first in range(0, len(frames) - config.window_frames + 1, config.stride_frames):
        start, end = first / fps, (first + config.window_frames) / fps
        flow_windows.append(flows[first:first + config.window_frames - 1])
        begin = int(round(start * rate))
        spectrograms.append(window_spectrogram(sound[begin:begin + per_window], config.window_frames, spec)[:, None])
        labels.append(OBSERVATION_CLASSES.index(window_class(segments, start, end, config.min_overlap_frames / fps)))
        audio_labels.append(NULL if labels[-1] == HUMAN and not heard else labels[-1])
    return WindowSet(np.stack(flow_windows), np.stack(spectrograms), np.array(labels),
                     np.full(len(labels), episode.index), np.array(audio_labels))


def audible_response(episode: Episode) -> bool:
    """Whether the episode's human events can be heard: the greeting's ``response_modalities``
    include speech (an episode that does not say is taken as audible)."""
    modalities = episode.meta.get("response_modalities")
    return not isinstance(modalities, list) or "speech" in modalities


def concatenate(sets: Sequence[WindowSet]) -> WindowSet:
    return WindowSet(*(np.concatenate([getattr(s, name) for s in sets])
                       for name in ("flow", "spectrogram", "labels", "episodes", "audio_labels")))


class SrlPerception:
    """The two trained classifiers, their input normalisation and the fusion (see the module docstring)."""

    def __init__(self, config: SrlConfig, video, audio, normalisation: dict[str, float], fusion: dict[str, Any],
                 metrics: dict[str, Any]):
        self.config, self.video, self.audio = config, video, audio
        self.normalisation, self.fusion, self.metrics = normalisation, fusion, metrics
        self.video.eval()
        self.audio.eval()
        self.flows = FlowCache()  # live windows overlap: each frame pair's flow is computed once

    # -- classifying -----------------------------------------------------------------------------
    def probabilities(self, flow: np.ndarray, spectrogram: np.ndarray, batch: int = 64) -> tuple[np.ndarray, np.ndarray]:
        """Each network's class probabilities for windows of features: two (N, 3) arrays."""
        import torch

        n = self.normalisation
        out_video, out_audio = [], []
        with torch.no_grad():
            for i in range(0, len(flow), batch):
                f = torch.from_numpy((flow[i:i + batch] / n["flow_scale"]).astype(np.float32))
                s = torch.from_numpy(normalise_spectrogram(spectrogram[i:i + batch], n))
                out_video.append(torch.softmax(self.video(f), 1).numpy())
                out_audio.append(torch.softmax(self.audio(s), 1).numpy())
        return np.concatenate(out_video), np.concatenate(out_audio)

    def fuse(self, video: np.ndarray, audio: np.ndarray) -> np.ndarray:
        """The fused class index of each window."""
        if self.fusion["kind"] == "learned":
            weights, bias = np.asarray(self.fusion["weights"]), np.asarray(self.fusion["bias"])
            return np.argmax(np.concatenate([video, audio], 1) @ weights + bias, 1)
        return tr_lfd_rule(video.argmax(1), audio.argmax(1))

    def classify(self, window: PerceptionWindow) -> tuple[str, np.ndarray, np.ndarray]:
        """The fused class of a live window and each network's probabilities."""
        spec = self.config.features
        frames = window.frames
        if len(frames) < 2:
            raise ValueError("learned perception needs the camera's frames: roll out with rendering")
        flow = window_flow(frames, spec.size, self.flows)[None]
        audio = window.audio if window.audio is not None else np.zeros(0, np.float32)
        spectrogram = window_spectrogram(audio, len(frames), spec)[None, :, None]
        with torch_threads(1):  # one window at a time, in a process per episode (learning.threads)
            video, sound = self.probabilities(flow, spectrogram)
        return OBSERVATION_CLASSES[int(self.fuse(video, sound)[0])], video[0], sound[0]

    # -- on disk ---------------------------------------------------------------------------------
    def save(self, folder: Path) -> Path:
        import torch

        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        for name, network in (("video", self.video), ("audio", self.audio)):
            tmp = folder / f".{name}.pt.tmp"
            torch.save(network.state_dict(), tmp)
            tmp.replace(folder / f"{name}.pt")
        write_json_atomic(folder / "perception.json", {
            "format": FORMAT, "version": VERSION, "config": self.config.to_dict(),
            "normalisation": self.normalisation, "fusion": self.fusion, "metrics": self.metrics})
        return folder

    @classmethod
    def load(cls, folder: Path) -> "SrlPerception":
        import torch

        folder = Path(folder)
        path = folder / "perception.json"
        data = read_json_object(path, ModelError, hint="train with `tlfd train greeting --perception srl`")
        if data.get("format") != FORMAT or data.get("version") != VERSION:
            raise ModelError(f"{path}: expected format '{FORMAT}' version {VERSION}")
        config = SrlConfig.from_dict(dict(data["config"]), str(path))
        video, audio = _networks(config)
        for name, network in (("video", video), ("audio", audio)):
            weights = folder / f"{name}.pt"
            try:
                network.load_state_dict(torch.load(weights, weights_only=True))
            except FileNotFoundError:
                raise ModelError(f"{weights}: no such file") from None
            except (RuntimeError, EOFError, ValueError) as error:
                raise ModelError(f"{weights}: not a checkpoint of this network "
                                 f"({str(error).splitlines()[0][:120]})") from None
        return cls(config, video, audio, data["normalisation"], data["fusion"], data.get("metrics", {}))


def normalise_spectrogram(spectrogram: np.ndarray, normalisation: dict[str, Any]) -> np.ndarray:
    """Each mel band centred and scaled by its training mean and spread: the bands where voices
    differ are quiet next to the low ones, and a single scale would drown them."""
    shape = (1, 1, 1, -1, 1)
    mean = np.reshape(np.asarray(normalisation["mel_mean"], np.float32), shape)
    std = np.reshape(np.asarray(normalisation["mel_std"], np.float32), shape)
    return ((spectrogram - mean) / std).astype(np.float32)


def tr_lfd_rule(video: np.ndarray, audio: np.ndarray) -> np.ndarray:
    """TR-LfD's fusion: HUMAN where the video says HUMAN and the audio NULL, else the audio's class."""
    return np.where((video == HUMAN) & (audio == NULL), HUMAN, audio)


def confusion(truth: np.ndarray, predicted: np.ndarray, smoothing: float = 0.0) -> dict[str, dict[str, float]]:
    """P(predicted | true) as {true: {predicted: p}}, with ``smoothing`` added to every count (a
    Laplace prior: an observation model with a hard 0 would rule an event out on one misread
    window); a class never seen gets the identity row."""
    matrix = {}
    for t, true_name in enumerate(OBSERVATION_CLASSES):
        row = predicted[truth == t]
        counts = np.array([np.sum(row == p) for p in range(len(OBSERVATION_CLASSES))], float)
        counts = counts + smoothing if len(row) else counts
        probabilities = counts / counts.sum() if counts.sum() else np.eye(len(OBSERVATION_CLASSES))[t]
        matrix[true_name] = {name: float(p) for name, p in zip(OBSERVATION_CLASSES, probabilities)}
    return matrix


def per_class_accuracy(truth: np.ndarray, predicted: np.ndarray) -> dict[str, float | None]:
    return {name: (float(np.mean(predicted[truth == k] == k)) if np.any(truth == k) else None)
            for k, name in enumerate(OBSERVATION_CLASSES)}


def class_weights(labels: np.ndarray):
    """Cross-entropy weights inverse to each class's share of ``labels`` (NULL dominates); 0 for an absent class."""
    import torch

    counts = np.bincount(labels, minlength=len(OBSERVATION_CLASSES)).astype(float)
    return torch.tensor(np.where(counts > 0, counts.sum() / np.maximum(counts, 1) / len(counts), 0.0),
                        dtype=torch.float32)


def _fit(network, inputs: np.ndarray, labels: np.ndarray, valid_inputs: np.ndarray, valid_labels: np.ndarray,
         config: SrlConfig, name: str, report: Callable[[str], None] | None, mirror_axis: int | None):
    """Adam on a class-weighted cross-entropy, keeping the weights of the best validation epoch."""
    import torch
    from tqdm import tqdm

    weights = class_weights(labels)
    loss_fn = torch.nn.CrossEntropyLoss(weight=weights)
    optimiser = torch.optim.Adam(network.parameters(), lr=config.learning_rate)
    rng = np.random.default_rng(config.seed)
    best, best_state, stale = -1.0, None, 0
    x_valid, y_valid = torch.from_numpy(valid_inputs), valid_labels
    for epoch in tqdm(range(config.epochs), desc=f"train {name} classifier", unit="epoch"):
        network.train()
        order = rng.permutation(len(labels))
        for i in range(0, len(order), config.batch_size):
            batch = order[i:i + config.batch_size]
            x = torch.from_numpy(inputs[batch])
            if mirror_axis is not None:
                flip = torch.from_numpy(rng.random(len(batch)) < 0.5)
                mirrored = torch.flip(x, dims=[mirror_axis])
                mirrored[:, :, 0] = -mirrored[:, :, 0]  # a mirrored flow moves the other way in x
                x = torch.where(flip[:, None, None, None, None], mirrored, x)
            optimiser.zero_grad()
            loss = loss_fn(network(x), torch.from_numpy(labels[batch]))
            loss.backward()
            optimiser.step()
        network.eval()
        with torch.no_grad():
            predicted = np.concatenate([network(x_valid[j:j + 64]).argmax(1).numpy() for j in range(0, len(x_valid), 64)])
        # Balanced accuracy: the mean of the per-class accuracies, so NULL's abundance does not decide.
        accuracies = [a for a in per_class_accuracy(y_valid, predicted).values() if a is not None]
        score = float(np.mean(accuracies))
        if score > best + 1e-6:
            best, stale = score, 0
            best_state = {k: v.clone() for k, v in network.state_dict().items()}
        else:
            stale += 1
        if report is not None:
            report(f"  {name} epoch {epoch + 1}: loss {float(loss):.3f}, validation balanced accuracy {score:.3f}")
        if stale >= config.patience:
            break
    network.load_state_dict(best_state)
    network.eval()
    return best


def _fit_fusion(video: np.ndarray, audio: np.ndarray, labels: np.ndarray, seed: int) -> dict[str, Any]:
    """A logistic regression from both networks' probabilities to the class (a learned fusion)."""
    import torch

    torch.manual_seed(seed)
    x = torch.from_numpy(np.concatenate([video, audio], 1).astype(np.float32))
    y = torch.from_numpy(labels)
    layer = torch.nn.Linear(x.shape[1], len(OBSERVATION_CLASSES))
    weights = class_weights(labels)
    optimiser = torch.optim.Adam(layer.parameters(), lr=0.05)
    for _ in range(300):
        optimiser.zero_grad()
        torch.nn.functional.cross_entropy(layer(x), y, weight=weights).backward()
        optimiser.step()
    return {"kind": "learned", "weights": layer.weight.detach().numpy().T.tolist(),
            "bias": layer.bias.detach().numpy().tolist()}


def train_perception(train: Sequence[Episode], validation: Sequence[Episode], fps: float, config: SrlConfig,
                     report: Callable[[str], None] | None = None) -> SrlPerception:
    """Train both classifiers on ``train``'s windows, choose the fusion and measure on ``validation``'s."""
    import torch
    from tqdm import tqdm

    if not train or not validation:
        raise DatasetError("learned perception needs training and validation participants")
    torch.manual_seed(config.seed)
    sets = {}
    for name, episodes in (("train", train), ("validation", validation)):
        sets[name] = concatenate([episode_windows(e, fps, config)
                                  for e in tqdm(episodes, desc=f"features ({name})", unit="episode")])
    tr, va = sets["train"], sets["validation"]
    flow_scale = float(np.std(tr.flow) + 1e-6)
    bands = np.moveaxis(tr.spectrogram, 3, 0).reshape(config.features.mel_bins, -1)
    normalisation = {"flow_scale": flow_scale, "mel_mean": bands.mean(1).tolist(),
                     "mel_std": (bands.std(1) + 1e-3).tolist()}
    normalise_flow = lambda f: (f / flow_scale).astype(np.float32)  # noqa: E731
    normalise_mel = lambda s: normalise_spectrogram(s, normalisation)  # noqa: E731
    video, audio = _networks(config)
    _fit(video, normalise_flow(tr.flow), tr.labels, normalise_flow(va.flow), va.labels, config, "video", report,
         mirror_axis=4 if config.mirror else None)
    _fit(audio, normalise_mel(tr.spectrogram), tr.audio_labels, normalise_mel(va.spectrogram), va.audio_labels,
         config, "audio", report, mirror_axis=None)
    perception = SrlPerception(config, video, audio, normalisation, {"kind": "rule"}, {})
    train_video, train_audio = perception.probabilities(tr.flow, tr.spectrogram)
    valid_video, valid_audio = perception.probabilities(va.flow, va.spectrogram)
    rule = tr_lfd_rule(valid_video.argmax(1), valid_audio.argmax(1))
    learned = _fit_fusion(train_video, train_audio, tr.labels, config.seed)
    perception.fusion = learned
    fused_learned = perception.fuse(valid_video, valid_audio)
    accuracy = {"rule": float(np.mean(rule == va.labels)), "learned": float(np.mean(fused_learned == va.labels))}
    chosen = "learned" if accuracy["learned"] > accuracy["rule"] else "rule"
    perception.fusion = learned if chosen == "learned" else {"kind": "rule"}
    fused = fused_learned if chosen == "learned" else rule
    perception.metrics = {
        "validation_windows": int(len(va.labels)), "train_windows": int(len(tr.labels)),
        "train_class_counts": dict(zip(OBSERVATION_CLASSES, np.bincount(tr.labels, minlength=3).tolist())),
        "fusion_accuracy": accuracy, "fusion": chosen,
        "per_class": {"video": per_class_accuracy(va.labels, valid_video.argmax(1)),
                      "audio": per_class_accuracy(va.labels, valid_audio.argmax(1)),
                      "audio_heard": per_class_accuracy(va.audio_labels, valid_audio.argmax(1)),
                      "fused": per_class_accuracy(va.labels, fused)},
        "confusion": {"video": confusion(va.labels, valid_video.argmax(1)),
                      "audio": confusion(va.labels, valid_audio.argmax(1)),
                      "fused": confusion(va.labels, fused)},
        # The ITBN's observation nodes: the fused confusion with one pseudo-count per cell.
        "observation_model": confusion(va.labels, fused, smoothing=1.0),
    }
    if report is not None:
        fused_acc = perception.metrics["per_class"]["fused"]
        report(f"perception on {len(va.labels)} validation windows: fusion {chosen} "
               f"(rule {accuracy['rule']:.3f}, learned {accuracy['learned']:.3f}); fused per class "
               + ", ".join(f"{k} {v:.3f}" for k, v in fused_acc.items() if v is not None))
    return perception


class LearnedObserver(Observer):
    """The SRL as an observer: a window's frames and sound in, the fused class out."""

    def __init__(self, perception: SrlPerception):
        self.perception = perception
        self.last: tuple[np.ndarray, np.ndarray] | None = None  # each network's probabilities, for recorders

    def observe(self, window: PerceptionWindow) -> str:
        observed, video, audio = self.perception.classify(window)
        self.last = (video, audio)
        return observed

    def scores(self) -> dict[str, float]:
        """Each network's probability of each class for the last window."""
        if self.last is None:
            return {}
        return {f"{modality}/{name}": float(p) for modality, probabilities in zip(("video", "audio"), self.last)
                for name, p in zip(OBSERVATION_CLASSES, probabilities)}
