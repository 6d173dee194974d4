"""Training a policy from a dataset's labels: the held-out split, then the policy's own learning.

The split: groups (the dataset's ``group_by``, the participants in the greeting; otherwise each
episode) are shuffled with ``config.split_seed`` after sorting, and the last
``round(test_fraction * n)`` are held out; the model records both, and ``evaluate --split test``
replays the held-out ones. Failed demonstrations (``meta.success`` false) are left out of
training, and the report says how many.

An ITBN-RM folder holds ``model.json`` (format ``tlfd-itbn-rm`` version 1), ``config.json`` (the
hyper-parameters, with ``type``), ``structure.dot``, ``structure.png`` when graphviz's ``dot`` is
installed, and ``structure.txt``. No pickle.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from formats.errors import DatasetError, UserError
from learning.dataset import load_dataset, split_groups, split_key
from learning.policies.factory import DEFAULT_POLICY, policy_class
from learning.policies.pretrained import TrainingData


def training_data(dataset, test_fraction: float, split_seed: int, data_dir: Path) -> TrainingData:
    """The training episodes of ``dataset``: its successful demonstrations outside the held-out groups."""
    keys = [split_key(e) for e in dataset.episodes]
    train_groups, test_groups = split_groups(keys, test_fraction, split_seed)
    held_out = set(test_groups)
    chosen = [e for e in dataset.episodes if split_key(e) not in held_out]
    train = [e for e in chosen if e.success]
    failed = len(chosen) - len(train)
    if len(train) < 2:
        raise DatasetError(f"{data_dir}: {len(train)} training episode(s) after holding out "
                           f"{', '.join(test_groups)}" + (f" and leaving out {failed} failed" if failed else "")
                           + "; learning needs at least 2 (generate more episodes)")
    info = {
        "dataset": str(Path(data_dir).resolve()),
        "dataset_seed": dataset.header.get("seed"),
        "split_key": dataset.group_by or "episode",
        "train_groups": train_groups,
        "test_groups": test_groups,
        "train_episodes": len(train),
        "test_episodes": len(dataset.episodes) - len(chosen),
        "failed_episodes_left_out": failed,
    }
    return TrainingData(dataset, tuple(train), info)


def train_model(task: str, data_dir: str | Path, out_dir: str | Path, config: Any | None = None,
                report: Callable[[str], None] | None = None, policy: str = DEFAULT_POLICY) -> Path:
    """Learn a ``policy`` (default the ITBN-RM) from the training groups of ``data_dir``; save it in ``out_dir``."""
    cls = policy_class(policy)
    config = config if config is not None else cls.default_config()
    dataset = load_dataset(data_dir, task)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise UserError(f"{out}: exists and is not a directory")
    data = training_data(dataset, config.test_fraction, config.split_seed, Path(data_dir))
    if report is not None:
        failed = data.info["failed_episodes_left_out"]
        report(f"{task}: training on {len(data.train)} episodes" +
               (f"; {failed} failed demonstration(s) left out" if failed else "; no failed demonstrations"))
    return cls.train(data, out, config, report)
