"""The DRQN baseline: a deep recurrent Q-network that learns the greeting end to end from demonstrations.

The network (the DRQN paper's Fig. 3): three CNN stacks of the same shape with separate weights,
one for each stream of a frame (the face crop, depth, the audio spectrogram; see
:mod:`learning.policies.drqn.features`), their outputs concatenated, two stacked batch-normalised LSTM
layers (Cooijmans et al.: the input and recurrent terms and the cell normalised separately; one
set of statistics for all time steps, ours), the last hidden state joined with the number of
prompts delivered so far, and a linear layer to Q-values over sd, prompt, reward and abort.

Training is Q-learning on the demonstrations arranged as experience replay. A state is a
listening window (what was observed after an sd or a prompt); the demonstrator's next action is
the action taken; its reward is ``reward_correct``, and its next state the following listening
window when the action was a prompt (else terminal). The three actions not taken are experience
too: ``reward_wrong`` and terminal, since where they would lead was never demonstrated (without
them nothing ties down their Q-values). The loss is the Huber (or squared) error of every
action's Q-value against ``r + gamma * max_a' Q_target(s', a')`` over the actions the protocol
allows in ``s'``; Adam; mini-batches of ``batch_size`` states; the target network is a copy of the
online one, synced every ``target_sync_updates`` updates. After the last update the
normalisations' inference statistics are averaged over the training windows under the final
weights (:func:`population_statistics`).

In the loop (:class:`DrqnPolicy`) the robot begins with sd; after each sd or prompt ends, the
policy listens: every observation window it reads the new frames and computes the Q-values of the
actions the protocol allows (prompt while prompts are left, reward, abort); from the shortest
listening after which a demonstrator rewarded (``min_listen_s``: before it the frames read would be
the first ones after the action, which no training state ends with) it rewards as soon as reward
has the highest value, and otherwise takes the best action once the listening has lasted as long
as the demonstrators' (``listen_quantile``). The policy reads its windows' perception
(frames, depth, the head's box, sound), not the observer's class, and heeds the executor's reports
of its actions' ends whatever ``action_end`` says.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from formats.atomic import write_json_atomic
from formats.errors import DatasetError, ModelError, UserError
from formats.jsonfile import read_json_object
from learning.demonstrations import Episode
from learning.policies.drqn.features import (
    ACTIONS, FrameImages, ListeningWindow, admissible, audio_image, context_sound, depth_image,
    episode_listening_windows, rgb_image,
)
from learning.policies.drqn.configuration_drqn import DrqnConfig, saved_config
from learning.policies.pretrained import Decision, ObservationWindow, Policy, PolicySnapshot, TrainingData
from learning.threads import torch_threads

__all__ = ["DrqnPolicy", "DrqnModel", "build_network", "fit_drqn", "q_values"]
MODEL_FORMAT = "tlfd-drqn"
MODEL_VERSION = 1
WEIGHTS = "model.pt"


# -- the network ---------------------------------------------------------------------------------
def build_network(config: DrqnConfig):
    """The DRQN (see the module docstring), with weights drawn from torch's current seed."""
    import torch
    from torch import nn
    from torch.nn import functional as F

    def batch_norm(module, x: torch.Tensor) -> torch.Tensor:
        if not isinstance(module, nn.BatchNorm1d):
            return module(x)
        # A lone row has no batch statistics: use the running ones.
        if module.training and x.shape[0] < 2:
            return F.batch_norm(x, module.running_mean, module.running_var, module.weight, module.bias,
                                training=False, eps=module.eps)
        return module(x)

    class BatchNormLstm(nn.Module):
        """One LSTM layer with batch-normalised input, recurrent and cell terms (Cooijmans et al.)."""

        def __init__(self, inputs: int, units: int):
            super().__init__()
            self.units = units
            self.input_weights = nn.Linear(inputs, 4 * units, bias=False)
            self.recurrent_weights = nn.Linear(units, 4 * units, bias=False)
            self.bias = nn.Parameter(torch.zeros(4 * units))
            with torch.no_grad():
                self.bias[units:2 * units] = 1.0  # forget gate open at first
            self.input_norm, self.recurrent_norm = nn.BatchNorm1d(4 * units), nn.BatchNorm1d(4 * units)
            self.cell_norm = nn.BatchNorm1d(units)
            for norm in (self.input_norm, self.recurrent_norm, self.cell_norm):
                nn.init.constant_(norm.weight, config.batch_norm_gain)
                nn.init.zeros_(norm.bias)

        def forward(self, x: torch.Tensor, lengths: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
            """Outputs (B, T, units) at every valid step, and the hidden state after each sequence's last."""
            batch, steps, _ = x.shape
            valid = torch.arange(steps)[None, :] < lengths[:, None]
            gates_in = x.new_zeros(batch, steps, 4 * self.units)
            gates_in[valid] = batch_norm(self.input_norm, self.input_weights(x[valid]))
            h = x.new_zeros(batch, self.units)
            c = x.new_zeros(batch, self.units)
            outputs = []
            for t in range(steps):
                rows = valid[:, t].nonzero().squeeze(1)
                gates = gates_in[rows, t] + self.bias
                if t > 0:  # h is 0 at the first step: normalising it would teach the statistics a variance of 0
                    gates = gates + batch_norm(self.recurrent_norm, self.recurrent_weights(h[rows]))
                i, f, g, o = gates.chunk(4, 1)
                c_new = torch.sigmoid(f) * c[rows] + torch.sigmoid(i) * torch.tanh(g)
                h_new = torch.sigmoid(o) * torch.tanh(batch_norm(self.cell_norm, c_new))
                c = c.index_copy(0, rows, c_new)
                h = h.index_copy(0, rows, h_new)
                outputs.append(h)
            return torch.stack(outputs, 1), h

    def stack(channels: int) -> nn.Sequential:
        return nn.Sequential(
            nn.Conv2d(channels, config.conv1_filters, 8, 4), nn.ReLU(),
            nn.Conv2d(config.conv1_filters, config.conv2_filters, 4, 2), nn.ReLU(),
            nn.Conv2d(config.conv2_filters, config.conv3_filters, 3, 1), nn.ReLU(),
            nn.Flatten())

    class Drqn(nn.Module):
        def __init__(self):
            super().__init__()
            self.rgb, self.depth, self.audio = stack(3), stack(1), stack(1)
            side = ((config.image_size - 8) // 4 + 1 - 4) // 2 + 1 - 2
            features = 3 * config.conv3_filters * side * side
            self.lstm = nn.ModuleList(
                [BatchNormLstm(features if k == 0 else config.lstm_units, config.lstm_units)
                 for k in range(config.lstm_layers)])
            self.q = nn.Linear(config.lstm_units + 1, len(ACTIONS))

        def encode(self, images: FrameImages) -> torch.Tensor:
            """Each frame's concatenated CNN features, (N, features)."""
            def tensor(a: np.ndarray) -> torch.Tensor:
                return torch.from_numpy(np.ascontiguousarray(a)).float() / 255.0

            return torch.cat([self.rgb(tensor(images.rgb)), self.depth(tensor(images.depth)),
                              self.audio(tensor(images.audio))], 1)

        def recur(self, features: torch.Tensor, lengths: torch.Tensor, prompts: torch.Tensor) -> torch.Tensor:
            """Q-values (B, actions) of padded frame features (B, T, F) with their lengths."""
            x, h = features, None
            for layer in self.lstm:
                x, h = layer(x, lengths)
            return self.q(torch.cat([h, prompts[:, None].float()], 1))

        def forward(self, sequences: Sequence[FrameImages], prompts: Sequence[int]) -> torch.Tensor:
            lengths = torch.tensor([len(s) for s in sequences])
            encoded = self.encode(FrameImages.stack(list(sequences))).split(lengths.tolist())
            padded = nn.utils.rnn.pad_sequence(list(encoded), batch_first=True)
            return self.recur(padded, lengths, torch.tensor(list(prompts)))

    return Drqn()


def q_values(network, sequences: Sequence[FrameImages], prompts: Sequence[int], batch: int = 32) -> np.ndarray:
    """The network's Q-values (N, actions) of listening windows, in evaluation mode."""
    import torch

    network.eval()
    out = []
    with torch.no_grad():
        for i in range(0, len(sequences), batch):
            out.append(network(sequences[i:i + batch], prompts[i:i + batch]).numpy())
    return np.concatenate(out) if out else np.zeros((0, len(ACTIONS)), np.float32)


def best_admissible(q: np.ndarray, prompts: int, max_prompts: int) -> int:
    """The action with the highest Q-value among those the protocol allows."""
    allowed = admissible(prompts, max_prompts)
    return allowed[int(np.argmax(q[allowed]))]


def _mirrored(images: FrameImages) -> FrameImages:
    return FrameImages(images.rgb[..., ::-1], images.depth[..., ::-1], images.audio)


def fit_drqn(windows: Sequence[ListeningWindow], config: DrqnConfig, max_prompts: int,
             report: Callable[[str], None] | None = None, progress: str | None = "train drqn",
             on_sync: Callable[[Any], None] | None = None):
    """Q-learning of a DRQN on listening windows arranged as experience replay (the module docstring).

    Returns (online network, training log). ``on_sync(network)`` sees the target network after each sync."""
    import copy

    import torch
    from tqdm import tqdm

    if len(windows) < 2:
        raise DatasetError(f"the DRQN needs at least 2 listening windows to learn from, got {len(windows)}")
    with torch_threads(config.threads):
        torch.manual_seed(config.seed)
        rng = np.random.default_rng(config.seed)
        online = build_network(config)
        target = copy.deepcopy(online)
        target.eval()
        optimiser = torch.optim.Adam(online.parameters(), lr=config.learning_rate)
        loss_fn = torch.nn.SmoothL1Loss() if config.loss == "huber" else torch.nn.MSELoss()
        # The state after a prompt is the episode's next listening window.
        following: list[int | None] = []
        for i, w in enumerate(windows):
            nxt = i + 1 if i + 1 < len(windows) and windows[i + 1].episode == w.episode else None
            following.append(nxt if ACTIONS[w.action] == "prompt" else None)
        updates, syncs, log = 0, 0, []
        steps = math.ceil(len(windows) / config.batch_size)
        bar = tqdm(total=config.epochs * steps, desc=progress, unit="batch", disable=progress is None, leave=False)
        for epoch in range(config.epochs):
            order = rng.permutation(len(windows))
            losses = []
            for start in range(0, len(order), config.batch_size):
                batch = [int(i) for i in order[start:start + config.batch_size]]
                if len(batch) < 2:  # batch normalisation needs two rows
                    continue
                mirror = rng.random(len(batch)) < config.mirror_probability
                views = [_mirrored(windows[i].images) if m else windows[i].images for i, m in zip(batch, mirror)]
                targets = np.full((len(batch), len(ACTIONS)), config.reward_wrong, np.float32)
                later = [(row, following[i]) for row, i in enumerate(batch) if following[i] is not None]
                bootstrap = np.zeros(len(batch), np.float32)
                if later:
                    with torch.no_grad():
                        q_next = target([windows[j].images for _, j in later], [windows[j].prompts for _, j in later]).numpy()
                    for (row, j), q in zip(later, q_next):
                        bootstrap[row] = q[admissible(windows[j].prompts, max_prompts)].max()
                for row, i in enumerate(batch):
                    targets[row, windows[i].action] = config.reward_correct + config.gamma * bootstrap[row]
                online.train()
                q = online(views, [windows[i].prompts for i in batch])
                loss = loss_fn(q, torch.from_numpy(targets))
                optimiser.zero_grad()
                loss.backward()
                optimiser.step()
                updates += 1
                losses.append(loss.item())
                if updates % config.target_sync_updates == 0:
                    target.load_state_dict(online.state_dict())
                    syncs += 1
                    if on_sync is not None:
                        on_sync(target)
                bar.update(1)
                bar.set_postfix(epoch=epoch + 1, loss=f"{losses[-1]:.3f}")
            log.append({"epoch": epoch + 1, "loss": float(np.mean(losses)) if losses else None})
            if report is not None:
                report(f"  drqn epoch {epoch + 1}/{config.epochs}: mean loss {log[-1]['loss']:.4f}")
        bar.close()
        population_statistics(online, windows, config.batch_size, rng)
    return online, {"epochs": log, "updates": updates, "target_syncs": syncs}


def population_statistics(network, windows: Sequence[ListeningWindow], batch_size: int,
                          rng: np.random.Generator) -> None:
    """Set the batch normalisations' inference statistics to their averages over the training
    windows in mini-batches, under the final weights (Ioffe and Szegedy's inference step), and
    leave the network in evaluation mode.

    The moving averages kept while training are no substitute: the LSTM's normalisations are
    called once per time step, so with torch's momentum of 0.1 they remember the last two
    mini-batches' last steps, under weights that have moved since, and on a small dataset they can
    make a network that chooses well in training mode choose reward everywhere."""
    import torch

    norms = [m for m in network.modules() if isinstance(m, torch.nn.BatchNorm1d)]
    momenta = [m.momentum for m in norms]
    for norm in norms:
        norm.reset_running_stats()
        norm.momentum = None  # a cumulative average over every call
    network.train()
    order = rng.permutation(len(windows))
    with torch.no_grad():
        for start in range(0, len(order), batch_size):
            batch = [windows[int(i)] for i in order[start:start + batch_size]]
            if len(batch) >= 2:
                network([w.images for w in batch], [w.prompts for w in batch])
    for norm, momentum in zip(norms, momenta):
        norm.momentum = momentum
    network.eval()


def dataset_windows(episodes: Sequence[Episode], fps: float, config: DrqnConfig,
                    progress: str | None = "read listening windows") -> list[ListeningWindow]:
    """The listening windows of every episode, in episode order."""
    from tqdm import tqdm

    lacking = [e for e in episodes if not isinstance(e.meta.get("depth"), str)]
    if lacking:
        raise DatasetError(f"{lacking[0].path / 'meta.json'}: no depth stream; the DRQN reads depth and the head's "
                           f"box (generate the dataset with `tlfd generate greeting --depth`)")

    windows: list[ListeningWindow] = []
    for episode in tqdm(episodes, desc=progress, unit="episode", disable=progress is None, leave=False):
        windows.extend(episode_listening_windows(episode, fps, config))
    return windows


def max_prompts_in(episodes: Sequence[Episode]) -> int:
    """The most prompts one demonstration gave."""
    return max((sum(s.label == "prompt" for s in e.segments) for e in episodes), default=0)


def listen_seconds(windows: Sequence[ListeningWindow], quantile: float) -> float:
    """How long the demonstrators listened before an action other than reward (the quantile)."""
    waits = [w.duration_s for w in windows if ACTIONS[w.action] != "reward"] or [w.duration_s for w in windows]
    return float(np.quantile(waits, quantile))


def shortest_reward_wait(windows: Sequence[ListeningWindow]) -> float:
    """The shortest listening the demonstrators did before a reward (0 with no reward demonstrated)."""
    return min((w.duration_s for w in windows if ACTIONS[w.action] == "reward"), default=0.0)


# -- the model on disk ---------------------------------------------------------------------------
@dataclasses.dataclass
class DrqnModel:
    """A trained DRQN with what running it needs: the frame size and rate it learned from, the
    prompt limit, how long to listen, how it was trained."""

    task: str
    network: Any
    config: DrqnConfig
    frame_size: tuple[int, int]  # (width, height) of the head camera's frames it learned from
    max_prompts: int
    listen_s: float
    min_listen_s: float  # the shortest listening before a demonstrated reward: no decision before it
    training: dict[str, Any]

    def to_json(self) -> dict[str, Any]:
        return {"format": MODEL_FORMAT, "version": MODEL_VERSION, "task": self.task,
                "frame_size": list(self.frame_size), "max_prompts": self.max_prompts,
                "listen_s": self.listen_s, "min_listen_s": self.min_listen_s, "actions": list(ACTIONS),
                "training": self.training}

    def save(self, model_dir: Path) -> Path:
        import torch

        model_dir = Path(model_dir)
        model_dir.mkdir(parents=True, exist_ok=True)
        tmp = model_dir / f".{WEIGHTS}.tmp"
        torch.save(self.network.state_dict(), tmp)
        tmp.replace(model_dir / WEIGHTS)
        write_json_atomic(model_dir / "model.json", self.to_json())
        self.config.save(model_dir / "config.json")
        return model_dir

    @classmethod
    def load(cls, model_dir: Path) -> "DrqnModel":
        import torch

        model_dir = Path(model_dir)
        if not model_dir.is_dir():
            raise ModelError(f"{model_dir}: no such model directory")
        config = saved_config(model_dir)
        path = model_dir / "model.json"
        data = read_json_object(path, ModelError, hint="train a model with `tlfd train --policy drqn`")
        problems = check_model_json(data, str(path))
        if problems:
            raise ModelError(problems[0])
        network = build_network(config)
        weights = model_dir / WEIGHTS
        try:
            network.load_state_dict(torch.load(weights, weights_only=True))
        except FileNotFoundError:
            raise ModelError(f"{weights}: no such file") from None
        except Exception as error:  # noqa: BLE001  (torch's loader raises many kinds on a damaged file)
            raise ModelError(f"{weights}: not a checkpoint of this network "
                             f"({str(error).splitlines()[0][:120] if str(error) else type(error).__name__})") from None
        network.eval()
        return cls(data["task"], network, config, tuple(data["frame_size"]), data["max_prompts"],
                   float(data["listen_s"]), float(data["min_listen_s"]), data.get("training", {}))


def check_model_json(data: dict[str, Any], source: str) -> list[str]:
    """Every problem of a DRQN ``model.json``."""
    if data.get("format") != MODEL_FORMAT:
        return [f"{source}: field 'format' must be '{MODEL_FORMAT}'"]
    if data.get("version") != MODEL_VERSION:
        return [f"{source}: field 'version' is {data.get('version')!r}; this reader knows {MODEL_VERSION}"]
    problems = []
    if not isinstance(data.get("task"), str) or not data["task"]:
        problems.append(f"{source}: field 'task' must be a non-empty string")
    size = data.get("frame_size")
    if not (isinstance(size, list) and len(size) == 2 and all(isinstance(v, int) and not isinstance(v, bool)
                                                               and v > 0 for v in size)):
        problems.append(f"{source}: field 'frame_size' must be [width, height] in pixels, got {size!r}")
    prompts = data.get("max_prompts")
    if isinstance(prompts, bool) or not isinstance(prompts, int) or prompts < 0:
        problems.append(f"{source}: field 'max_prompts' must be an integer >= 0, got {prompts!r}")
    for name in ("listen_s", "min_listen_s"):
        listen = data.get(name)
        if isinstance(listen, bool) or not isinstance(listen, (int, float)) or not math.isfinite(listen) or listen < 0:
            problems.append(f"{source}: field '{name}' must be a number >= 0 (seconds), got {listen!r}")
    if data.get("actions") != list(ACTIONS):
        problems.append(f"{source}: field 'actions' must be {list(ACTIONS)}, got {data.get('actions')!r}")
    if not isinstance(data.get("training", {}), dict):
        problems.append(f"{source}: field 'training' must be an object")
    return problems


def train_drqn(data: TrainingData, config: DrqnConfig, report: Callable[[str], None] | None = None,
               on_sync: Callable[[Any], None] | None = None) -> DrqnModel:
    """Learn a DRQN from the training episodes of ``data`` (the dataset must have depth)."""
    dataset = data.dataset
    config = dataclasses.replace(config, fps=float(dataset.fps))
    windows = dataset_windows(data.train, dataset.fps, config)
    max_prompts = max_prompts_in(data.train)
    if report is not None:
        report(f"drqn: {len(windows)} listening windows of {len(data.train)} episodes; "
               f"{config.epochs} epochs of mini-batches of {config.batch_size}, target synced every "
               f"{config.target_sync_updates} updates")
    network, log = fit_drqn(windows, config, max_prompts, report, on_sync=on_sync)
    header = dataset.header
    return DrqnModel(dataset.task, network, config, (int(header["width"]), int(header["height"])), max_prompts,
                     listen_seconds(windows, config.listen_quantile), shortest_reward_wait(windows),
                     {**data.info, "listening_windows": len(windows), **log})


# -- the policy ----------------------------------------------------------------------------------
class DrqnPolicy(Policy):
    """The DRQN in the loop (see the module docstring)."""

    type = "drqn"
    perception_streams = ("depth", "head_box")

    @property
    def required_frame_size(self) -> tuple[int, int]:
        return tuple(self.model.frame_size)

    def __init__(self, model: DrqnModel, action_end: str = "reported"):
        super().__init__(action_end)
        self.model = model
        self.config = model.config
        self.reset()

    # -- the Policy contract -------------------------------------------------------------------
    @property
    def task(self) -> str:
        return self.model.task

    @property
    def training(self) -> dict[str, Any]:
        return self.model.training

    def demonstrated_repeats(self, label: str) -> int:
        if label == "prompt":
            return self.model.max_prompts
        return 1 if label in ACTIONS else 0

    @classmethod
    def from_pretrained(cls, model_dir: Path, action_end: str = "reported", **_: Any) -> "DrqnPolicy":
        return cls(DrqnModel.load(Path(model_dir)), action_end=action_end)

    @classmethod
    def check(cls, model_dir: Path) -> list[str]:
        model_dir = Path(model_dir)
        problems = []
        try:
            saved_config(model_dir)
        except ModelError as error:
            problems.append(str(error))
        try:
            data = read_json_object(model_dir / "model.json", ModelError)
        except ModelError as error:
            return problems + [str(error)]
        found = check_model_json(data, str(model_dir / "model.json"))
        if not problems and not found:
            found = super().check(model_dir)
        return problems + found

    @classmethod
    def default_config(cls) -> DrqnConfig:
        return DrqnConfig()

    @classmethod
    def load_config(cls, path: Path) -> DrqnConfig:
        return DrqnConfig.load(path)

    @classmethod
    def train(cls, data: TrainingData, out_dir: Path, config: DrqnConfig | None = None,
              report: Callable[[str], None] | None = None) -> Path:
        model = train_drqn(data, config or DrqnConfig(), report)
        out = model.save(Path(out_dir))
        if report is not None:
            report(f"model: {out / WEIGHTS} ({model.training['updates']} updates, "
                   f"{model.training['target_syncs']} target syncs); listens {model.min_listen_s:.2f} s at least "
                   f"and {model.listen_s:.2f} s at most")
        return out

    # -- running -------------------------------------------------------------------------------
    def reset(self) -> None:
        self.decisions: list[Decision] = []
        self.prompts = 0
        self.phase = "start"  # start, acting, listening, finished
        self.listen_start_s = 0.0
        self.first_frame = 0
        self.features: dict[int, Any] = {}  # frame index -> its CNN features
        self.audio = np.zeros(0, np.float32)
        self.audio_rate: int | None = None
        self.last_q: np.ndarray | None = None

    @property
    def finished(self) -> bool:
        return self.phase == "finished"

    def action_finished(self, end_s: float) -> None:
        """The robot's last action ended at ``end_s``: listening begins (heeded whatever ``action_end``)."""
        if self.phase != "acting":
            return
        self.phase = "listening"
        self.listen_start_s = end_s
        self.first_frame = int(math.ceil(end_s * self.config.fps - 1e-9))
        self.features = {}
        self.last_q = None

    def step(self, window: ObservationWindow) -> str | None:
        if self.phase == "start":
            return self._act(ACTIONS.index("sd"), window.end_s, 1.0)
        if self.phase != "listening":
            return None
        self._read(window)
        if not self.features:
            return None
        import torch

        with torch.no_grad(), torch_threads(1):  # one decision, one process an episode
            self.model.network.eval()
            frames = sorted(self.features)[-self.config.max_frames:]
            sequence = torch.stack([self.features[k] for k in frames])[None]
            q = self.model.network.recur(sequence, torch.tensor([len(frames)]), torch.tensor([self.prompts]))[0].numpy()
        self.last_q = q
        best = best_admissible(q, self.prompts, self.model.max_prompts)
        listened = window.end_s - self.listen_start_s
        if listened < self.model.min_listen_s:
            return None
        if ACTIONS[best] == "reward" or listened >= self.model.listen_s:
            allowed = admissible(self.prompts, self.model.max_prompts)
            confidence = np.exp(q[allowed] - q[allowed].max())
            return self._act(best, window.end_s, float(confidence[allowed.index(best)] / confidence.sum()))
        return None

    def _read(self, window: ObservationWindow) -> None:
        """Keep the window's sound and encode its new frames of the listening window."""
        perception = window.perception
        if perception is None or len(perception.frames) == 0:
            raise UserError("the DRQN policy reads the camera's frames: roll out with rendering")
        depth, boxes = getattr(perception, "depth", None), getattr(perception, "head_boxes", None)
        if depth is None or boxes is None:
            raise UserError("the DRQN policy needs the depth camera and the head's box in its windows "
                            "(the greeting session provides them to a policy whose perception_streams ask)")
        height, width = perception.frames.shape[1:3]
        if (width, height) != tuple(self.model.frame_size):
            w, h = self.model.frame_size
            raise UserError(f"the DRQN learned from {w}x{h} frames, the loop films {width}x{height}: "
                            f"film at {w}x{h}")
        self._keep_audio(perception)
        config, fps = self.config, self.config.fps
        import torch

        for i, t in enumerate(perception.frame_times):
            k = int(round(float(t) * fps))
            if k < self.first_frame or (k - self.first_frame) % config.frame_stride or k in self.features:
                continue
            images = FrameImages(rgb_image(perception.frames[i], boxes[i], config.image_size)[None],
                                 depth_image(depth[i], config.image_size, config)[None],
                                 self._audio_image(k)[None])
            with torch.no_grad(), torch_threads(1):
                self.model.network.eval()
                self.features[k] = self.model.network.encode(images)[0]

    def _keep_audio(self, perception) -> None:
        if perception.audio is None or perception.audio_rate is None:
            return
        rate = int(perception.audio_rate)
        self.audio_rate = rate
        begin = int(round(perception.start_s * rate))
        end = begin + len(perception.audio)
        if end > len(self.audio):
            self.audio = np.concatenate([self.audio, np.zeros(end - len(self.audio), np.float32)])
        self.audio[begin:end] = perception.audio

    def _audio_image(self, frame: int) -> np.ndarray:
        config = self.config
        rate = self.audio_rate or 16_000
        sound = context_sound(self.audio, frame, rate, config.fps, config, self.listen_start_s)
        return audio_image(sound, rate, config.fps, config)

    def _act(self, action: int, t: float, confidence: float) -> str:
        label = ACTIONS[action]
        self.decisions.append(Decision(t, label, "action", confidence))
        if label == "prompt":
            self.prompts += 1
        self.phase = "finished" if label in ("reward", "abort") else "acting"
        return label

    def snapshot(self, t: float) -> PolicySnapshot:
        candidates: dict[str, float] = {}
        scalars: dict[str, float] = {}
        if self.phase == "listening":
            scalars["listen_left_s"] = max(0.0, self.model.listen_s - (t - self.listen_start_s))
            if self.last_q is not None:
                for k in admissible(self.prompts, self.model.max_prompts):
                    candidates[ACTIONS[k]] = float(self.last_q[k])
        q = ", ".join(f"{a} {v:.3f}" for a, v in candidates.items()) or "(none yet)"
        text = (f"**t = {t:.2f} s**\n\n- phase: {self.phase}\n- prompts so far: {self.prompts}\n"
                f"- frames listened: {len(self.features)}\n- Q-values: {q}\n")
        return PolicySnapshot(t, candidates, scalars, text)
