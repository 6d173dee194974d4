"""A GTI-like baseline (Mandlekar et al. 2020, "Learning to Generalize Across Long-Horizon Tasks from
Human Demonstrations"), the MSS paper's comparison: its high-level planner, a conditional VAE that
proposes the next goal from the current observation, over frame embeddings.

- **Encoder**: a ResNet-18 (four stages of two basic blocks, 64 to 512 channels, 11 M weights)
  trained here from random weights on the training demonstrators' frames, each labelled with the
  sub-task in progress; its 64-number embedding is the planner's observation. Written out here
  because the torchvision wheel the package index serves is built against CUDA torch and does not
  import beside the CPU torch this project pins.
- **Planner**: a cVAE over embeddings. Its encoder q(z | o, g) and decoder p(g | z, o) are MLPs, the
  prior N(0, I); it is trained on (observation, goal) pairs: an observation from just before a
  sub-task starts (``observation_before_s``) until half a second into it, and the goal, the frame
  at the sub-task's end.
- **Choosing**: the decoder's goal for the prior's mean z = 0, from the current frame; the chosen
  sub-task is that of the training demonstrations' end-of-segment embedding nearest to it.

Where it departs from GTI: GTI's planner proposes goal *images* a fixed horizon ahead and is
trained end to end with its encoder (and a low-level goal-conditioned policy); here the goal is the
end of the next sub-task, in the space of an encoder trained apart on sub-task labels, read back
as a sub-task by nearest neighbour, and the skills are the demonstrations' own. Like GTI it sees
only the current observation: it keeps no memory of what has been done.

On disk: ``config.json`` (``"type": "gti"``), ``gti.pt`` (encoder and planner weights, loaded with
``weights_only=True``), ``model.json`` (the goal bank, the terminal sub-tasks, the split, metrics).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from formats.atomic import write_json_atomic
from formats.dataset import Episode
from formats.errors import ModelError, UserError
from formats.jsonfile import read_json_object
from learning.policies.gti.configuration_gti import GtiConfig
from learning.policies.feature_policy import SubtaskVisualPolicy, terminal_subtasks
from learning.policies.pretrained import CameraFrames, Decision, PolicySnapshot, TrainingData

FORMAT = "tlfd-gti"
VERSION = 1


def build_encoder(config: GtiConfig, classes: int):
    """ResNet-18 (He et al. 2016) with an embedding layer and a sub-task head."""
    from torch import nn

    class Block(nn.Module):
        def __init__(self, inputs: int, outputs: int, stride: int) -> None:
            super().__init__()
            self.body = nn.Sequential(
                nn.Conv2d(inputs, outputs, 3, stride, 1, bias=False), nn.BatchNorm2d(outputs), nn.ReLU(inplace=True),
                nn.Conv2d(outputs, outputs, 3, 1, 1, bias=False), nn.BatchNorm2d(outputs))
            self.shortcut = nn.Identity() if stride == 1 and inputs == outputs else nn.Sequential(
                nn.Conv2d(inputs, outputs, 1, stride, bias=False), nn.BatchNorm2d(outputs))
            self.relu = nn.ReLU(inplace=True)

        def forward(self, x):
            return self.relu(self.body(x) + self.shortcut(x))

    class Encoder(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            stages, inputs = [], 64
            for k, outputs in enumerate((64, 128, 256, 512)):
                stride = 1 if k == 0 else 2
                stages += [Block(inputs, outputs, stride), Block(outputs, outputs, 1)]
                inputs = outputs
            self.features = nn.Sequential(
                nn.Conv2d(3, 64, 7, 2, 3, bias=False), nn.BatchNorm2d(64), nn.ReLU(inplace=True),
                nn.MaxPool2d(3, 2, 1), *stages, nn.AdaptiveAvgPool2d(1), nn.Flatten())
            self.embed = nn.Linear(512, config.embedding)
            self.head = nn.Linear(config.embedding, classes)

        def embedding(self, x):
            return self.embed(self.features(x))

        def forward(self, x):
            return self.head(self.embedding(x))

    return Encoder()


def build_planner(config: GtiConfig):
    """The cVAE: ``posterior(o, g) -> (mu, log variance)``, ``decode(z, o) -> g``."""
    from torch import nn

    hidden = 128

    class Planner(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.posterior = nn.Sequential(nn.Linear(2 * config.embedding, hidden), nn.ReLU(),
                                           nn.Linear(hidden, 2 * config.latent))
            self.decoder = nn.Sequential(nn.Linear(config.latent + config.embedding, hidden), nn.ReLU(),
                                         nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, config.embedding))

        def decode(self, z, observation):
            import torch

            return self.decoder(torch.cat([z, observation], dim=1))

    return Planner()


def _images(frames: np.ndarray):
    import torch

    return torch.from_numpy(np.ascontiguousarray(frames)).permute(0, 3, 1, 2).float().div(255.0)


def embed(encoder, frames: np.ndarray, batch: int = 128) -> np.ndarray:
    """Embeddings ``(N, E)`` of uint8 frames ``(N, S, S, 3)``."""
    import torch

    encoder.eval()
    with torch.no_grad():
        return np.concatenate([encoder.embedding(_images(frames[i:i + batch])).numpy()
                               for i in range(0, len(frames), batch)]) if len(frames) else \
            np.zeros((0, encoder.embed.out_features), np.float32)


def _segments(episode: Episode, labels: Sequence[str]):
    return sorted((s for s in episode.segments if s.label in labels), key=lambda s: s.start_frame)


def observation_frame(segments, j: int, frames: int, frame_loss: float = 0.0) -> int:
    """The frame a decision of sub-task ``j`` is taken on: the (trimmed) end of the sub-task before
    it, the first frame for the first decision (as the loop's idle robot sees it)."""
    from learning.policies.feature_state import trimmed

    if j == 0:
        return 0
    previous = segments[j - 1]
    _, end = trimmed(previous.start_frame, min(previous.end_frame, frames), frame_loss)
    return max(0, end - 1)


class GtiModel:
    """The trained encoder and planner, and the goal bank (end-of-segment embeddings and their sub-tasks)."""

    def __init__(self, config: GtiConfig, labels: Sequence[str], encoder, planner, bank: np.ndarray,
                 bank_labels: np.ndarray) -> None:
        self.config, self.labels = config, tuple(labels)
        self.encoder, self.planner = encoder, planner
        self.bank, self.bank_labels = np.asarray(bank, np.float32), np.asarray(bank_labels, np.int64)

    def choose(self, observations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(sub-task index, distances to each sub-task's nearest goal) for frames ``(N, S, S, 3)``."""
        import torch

        obs = embed(self.encoder, observations)
        with torch.no_grad():
            self.planner.eval()
            goal = self.planner.decode(torch.zeros(len(obs), self.config.latent), torch.from_numpy(obs)).numpy()
        distances = ((goal[:, None, :] - self.bank[None]) ** 2).sum(axis=2)
        per_label = np.full((len(obs), len(self.labels)), np.inf)
        for k in range(len(self.labels)):
            mine = self.bank_labels == k
            if mine.any():
                per_label[:, k] = distances[:, mine].min(axis=1)
        return per_label.argmin(axis=1), per_label


def _pairs(episodes: Sequence[Episode], videos: dict[int, np.ndarray], labels: Sequence[str], config: GtiConfig,
           fps: float, rng: np.random.Generator):
    """(observation frame, goal frame, sub-task) for every decision, with observations drawn around it."""
    observations, goals, classes = [], [], []
    before = int(round(config.observation_before_s * fps))
    after = int(round(0.5 * fps))
    for episode in episodes:
        frames, segments = videos[episode.index], _segments(episode, labels)
        for j, segment in enumerate(segments):
            anchor = observation_frame(segments, j, len(frames))
            low, high = max(0, anchor - before), min(len(frames) - 1, max(anchor, segment.start_frame) + after)
            goal = min(segment.end_frame, len(frames)) - 1
            for k in rng.integers(low, high + 1, size=8):
                observations.append(frames[k])
                goals.append(frames[goal])
                classes.append(labels.index(segment.label))
    return np.stack(observations), np.stack(goals), np.array(classes, np.int64)


def train_gti(episodes: Sequence[Episode], labels: Sequence[str], fps: float, config: GtiConfig,
              report: Callable[[str], None] | None = None, progress: bool = True) -> tuple[GtiModel, dict[str, Any]]:
    """Train the encoder, then the planner, on ``episodes``; returns the model and its training figures."""
    import torch
    from tqdm import tqdm

    from learning.perception.modeling_itr import read_frames
    from learning.threads import torch_threads

    began = time.perf_counter()
    with torch_threads(config.threads):
        videos = {e.index: read_frames(e, config.image_size) for e in episodes}
        torch.manual_seed(config.seed)
        rng = np.random.default_rng(config.seed)
        encoder = build_encoder(config, len(labels))
        optimiser = torch.optim.Adam(encoder.parameters(), lr=config.learning_rate)
        loss_fn = torch.nn.CrossEntropyLoss()
        segments = [(e.index, s) for e in episodes for s in _segments(e, labels)]
        for _ in tqdm(range(config.encoder_epochs), desc="gti: ResNet-18 encoder", unit="epoch", disable=not progress):
            encoder.train()
            picks = [(index, int(k), labels.index(s.label)) for index, s in segments
                     for k in rng.integers(s.start_frame, min(s.end_frame, len(videos[index])),
                                           size=config.frames_per_segment)]
            order = rng.permutation(len(picks))
            for first in range(0, len(order), config.batch_size):
                chunk = [picks[i] for i in order[first:first + config.batch_size]]
                frames = np.stack([videos[i][k] for i, k, _ in chunk])
                shift = rng.integers(-3, 4, size=2)
                frames = np.roll(frames, tuple(int(s) for s in shift), axis=(1, 2))
                loss = loss_fn(encoder(_images(frames)), torch.tensor([c for _, _, c in chunk]))
                optimiser.zero_grad()
                loss.backward()
                optimiser.step()
        encoder.eval()
        observations, goals, classes = _pairs(episodes, videos, labels, config, fps, rng)
        obs, goal = torch.from_numpy(embed(encoder, observations)), torch.from_numpy(embed(encoder, goals))
        planner = build_planner(config)
        optimiser = torch.optim.Adam(planner.parameters(), lr=config.learning_rate)
        for _ in range(config.cvae_epochs):
            planner.train()
            mu, log_var = planner.posterior(torch.cat([obs, goal], dim=1)).chunk(2, dim=1)
            z = mu + torch.randn_like(mu) * (0.5 * log_var).exp()
            reconstruction = ((planner.decode(z, obs) - goal) ** 2).sum(dim=1).mean()
            kl = 0.5 * (mu ** 2 + log_var.exp() - 1.0 - log_var).sum(dim=1).mean()
            loss = reconstruction + config.beta * kl
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
        planner.eval()
        bank_frames, bank_labels = [], []
        for e in episodes:
            for s in _segments(e, labels):
                bank_frames.append(videos[e.index][min(s.end_frame, len(videos[e.index])) - 1])
                bank_labels.append(labels.index(s.label))
        model = GtiModel(config, labels, encoder, planner, embed(encoder, np.stack(bank_frames)), np.array(bank_labels))
        chosen, _ = model.choose(observations)
        figures = {"train_decision_accuracy": float((chosen == classes).mean()), "pairs": len(classes),
                   "goal_bank": len(bank_labels), "reconstruction": reconstruction.item(), "kl": kl.item(),
                   "train_s": round(time.perf_counter() - began, 1)}
    if report is not None:
        report(f"gti: ResNet-18 encoder and cVAE planner on {len(episodes)} demonstrations "
               f"({figures['pairs']} observation-goal pairs) in {figures['train_s']:.0f} s; "
               f"training decisions chosen right {100 * figures['train_decision_accuracy']:.1f}%")
    return model, figures


def gti_choices(model: GtiModel, episodes: Sequence[Episode], frame_loss: float = 0.0) -> np.ndarray:
    """The sub-task (index) chosen at every decision of ``episodes``, in order, each on its observation
    frame (``frame_loss`` trims the sub-task before it, as :mod:`learning.policies.feature_state` does)."""
    from learning.perception.modeling_itr import read_frames

    chosen = []
    for episode in episodes:
        frames, segments = read_frames(episode, model.config.image_size), _segments(episode, model.labels)
        if segments:
            observations = np.stack([frames[observation_frame(segments, j, len(frames), frame_loss)]
                                     for j in range(len(segments))])
            chosen.append(model.choose(observations)[0])
    return np.concatenate(chosen) if chosen else np.zeros(0, np.int64)


def evaluate_gti(model: GtiModel, episodes: Sequence[Episode], frame_loss: float = 0.0) -> tuple[int, int]:
    """(correct, decisions) of the next sub-task on ``episodes``."""
    truth = [model.labels.index(s.label) for e in episodes for s in _segments(e, model.labels)]
    chosen = gti_choices(model, episodes, frame_loss)
    return int((chosen == np.array(truth, np.int64)).sum()), len(truth)


class GtiPolicy(SubtaskVisualPolicy):
    """The GTI-like planner in the loop: the latest frame in, the nearest goal's sub-task out."""

    type = "gti"
    needs_features = True  # trained on the video features' split of demonstrators

    def __init__(self, config: GtiConfig, record: dict[str, Any], model: GtiModel) -> None:
        super().__init__("observed")
        self.config, self.record, self.model = config, record, model
        self.labels = model.labels
        self.latencies_s: list[float] = []
        self.reset()

    def reset(self) -> None:
        self.decisions: list[Decision] = []
        self._latest: np.ndarray | None = None
        self._fresh = False
        self._last_action: str | None = None
        self._last: dict[str, Any] | None = None

    def _see(self, frames: CameraFrames) -> None:
        if len(frames.times):
            frame = frames.frames[-1]
            size = self.config.image_size
            if frame.shape[:2] != (size, size):
                import cv2

                frame = cv2.resize(frame, (size, size), interpolation=cv2.INTER_AREA)
            self._latest, self._fresh = frame, True

    def _decide(self, t: float) -> str | None:
        if not self._fresh:
            return None  # nothing seen since the last decision
        began = time.perf_counter()
        chosen, distances = self.model.choose(self._latest[None])
        self.latencies_s.append(time.perf_counter() - began)
        label = self.labels[int(chosen[0])]
        weights = np.exp(-(distances[0] - distances[0].min()))
        self._last = {"t": t, "scores": weights / weights.sum(), "frame": self._latest}
        self._fresh, self._last_action = False, label
        self.decisions.append(Decision(t, label, "action", float(self._last["scores"][int(chosen[0])])))
        return label

    def snapshot(self, t: float) -> PolicySnapshot:
        if self._last is None:
            return PolicySnapshot(t, {}, {}, f"**t = {t:.2f} s** · no decision yet")
        candidates = {label: float(p) for label, p in zip(self.labels, self._last["scores"])}
        text = (f"**last decision at {self._last['t']:.1f} s**: {self._last_action}, the sub-task of the goal "
                "nearest to the cVAE's proposal from the current frame (candidates: softmax of minus the "
                "squared distance to each sub-task's nearest goal)")
        return PolicySnapshot(t, candidates, {}, text, {"clip": self._last["frame"]})

    # -- on disk ---------------------------------------------------------------------------------
    @classmethod
    def default_config(cls) -> GtiConfig:
        return GtiConfig()

    @classmethod
    def load_config(cls, path: Path) -> GtiConfig:
        return GtiConfig.load(path)

    @classmethod
    def from_pretrained(cls, model_dir: Path, **_: Any) -> "GtiPolicy":
        import torch

        model_dir = Path(model_dir)
        try:
            config = GtiConfig.load(model_dir / "config.json")
        except ValueError as error:
            raise ModelError(f"{model_dir / 'config.json'}: {error}") from None
        path = model_dir / "model.json"
        record = read_json_object(path, ModelError, hint="train with `tlfd train tea --features --policy gti`")
        if record.get("format") != FORMAT or record.get("version") != VERSION:
            raise ModelError(f"{path}: not a {FORMAT} version {VERSION} file")
        try:
            labels = [str(x) for x in record["labels"]]
            bank = np.array(record["goal_bank"], dtype=np.float32)
            bank_labels = np.array(record["goal_labels"], dtype=np.int64)
        except (KeyError, TypeError, ValueError) as error:
            raise ModelError(f"{path}: malformed ({error})") from None
        if bank.ndim != 2 or bank.shape[1] != config.embedding or len(bank_labels) != len(bank):
            raise ModelError(f"{path}: the goal bank must be goals x {config.embedding} with a label each")
        encoder, planner = build_encoder(config, len(labels)), build_planner(config)
        try:
            weights = torch.load(model_dir / "gti.pt", weights_only=True)
            encoder.load_state_dict(weights["encoder"])
            planner.load_state_dict(weights["planner"])
        except (FileNotFoundError, RuntimeError, OSError, EOFError, KeyError) as error:
            raise ModelError(f"{model_dir / 'gti.pt'}: {str(error).splitlines()[0]}") from None
        encoder.eval(), planner.eval()
        return cls(config, record, GtiModel(config, labels, encoder, planner, bank, bank_labels))

    @classmethod
    def train(cls, data: TrainingData, out_dir: Path, config: GtiConfig | None = None,
              report: Callable[[str], None] | None = None) -> Path:
        """Train on the features' training demonstrators (``--features`` holds them out), so that the
        baseline is scored on the same held-out demonstrators as the max-entropy policy."""
        import torch

        config = config or cls.default_config()
        out_dir = Path(out_dir)
        split = data.info.get("features", {}).get("split")
        if not split:
            raise UserError("the gti baseline trains on the video features' demonstrators: train the features "
                            "with it (features=True)")
        by_index = {e.index: e for e in data.dataset.episodes}
        train = [by_index[i] for i in split["train_episodes"] if i in by_index and by_index[i].success]
        test = [by_index[i] for i in split["test_episodes"] if i in by_index and by_index[i].success]
        labels = list(data.dataset.labels)
        model, figures = train_gti(train, labels, data.dataset.fps, config, report)
        correct, total = evaluate_gti(model, test)
        figures["test_decision_accuracy"] = correct / total if total else None
        tmp = out_dir / f".gti.pt.tmp-{os.getpid()}"
        torch.save({"encoder": model.encoder.state_dict(), "planner": model.planner.state_dict()}, tmp)
        os.replace(tmp, out_dir / "gti.pt")
        config.save(out_dir / "config.json")
        write_json_atomic(out_dir / "model.json", {
            "format": FORMAT, "version": VERSION, "task": data.dataset.task, "labels": labels,
            "terminal": terminal_subtasks(train),
            "goal_bank": np.round(model.bank, 6).tolist(), "goal_labels": model.bank_labels.tolist(),
            "metrics": figures,
            "training": {**data.info, "test_groups": split.get("test", []), "train_groups": split.get("train", [])}})
        if report is not None and total:
            report(f"gti: next sub-task on the held-out demonstrators' {total} decisions: "
                   f"{100 * correct / total:.1f}% ({', '.join(split.get('test', []))})")
        return out_dir
