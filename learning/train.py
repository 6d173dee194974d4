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

import dataclasses
import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

from formats.errors import DatasetError, ParameterError, UserError
from formats.jsonfile import read_json_object
from learning.demonstrations import load_dataset, split_groups, split_key
from learning.policies.factory import DEFAULT_POLICY, policy_class
from learning.policies.pretrained import TrainingData


def training_data(dataset, test_fraction: float, split_seed: int, data_dir: Path) -> TrainingData:
    """The training episodes of ``dataset``: its successful demonstrations outside the held-out groups."""
    keys = [split_key(e) for e in dataset.episodes]
    train_groups, test_groups = split_groups(keys, test_fraction, split_seed)
    held_out = set(test_groups)
    chosen = [e for e in dataset.episodes if split_key(e) not in held_out]
    train = [e for e in chosen if e.success]
    failed = len(chosen) - len(train) + len(dataset.left_out)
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
        # The dataset's --perturb (dataset.json's perturb: spec, levels, custom ranges), or None at level 0:
        # what evaluate --stress --stress-held-out counts as inside the training range.
        "perturb": dataset.header.get("perturb"),
        # A tea recipe that repeats sub-tasks (dataset.json's recipe): the rollouts make that recipe.
        **({"recipe": dataset.header["recipe"]} if dataset.header.get("recipe") else {}),
    }
    return TrainingData(dataset, tuple(train), info)


PERCEPTIONS = ("none", "srl")


def train_model(task: str, data_dir: str | Path, out_dir: str | Path, config: Any | None = None,
                report: Callable[[str], None] | None = None, policy: str = DEFAULT_POLICY,
                perception: str = "none", perception_config: Any | None = None, features: bool = False,
                features_config: Any | None = None, segments: str | Path | None = None,
                features_from: str | Path | None = None) -> Path:
    """Learn a ``policy`` (default the ITBN-RM) from the training groups of ``data_dir``; save it in ``out_dir``.

    The policy is trained into a fresh hidden folder beside ``out_dir``, which replaces ``out_dir``
    as a whole only when training succeeded: a retrained model keeps nothing of the old one (no
    stale ``eval-*/metrics.json``), and a failed training leaves the old model as it was. Since the
    old folder is deleted, ``out_dir`` must be absent, an empty folder or a model folder (one with
    ``config.json``); anything else is refused, so that ``--out ~/Documents`` never deletes a
    user's files.

    ``perception="srl"`` also trains TR-LfD's window classifiers (:mod:`learning.perception.modeling_srl`)
    into ``out_dir/perception``: on the training groups less a validation share of them, whose
    windows then give the policy's observation probabilities (the fused classifiers' confusion),
    in place of the hand-set matrix. The held-out test groups are in neither.

    ``segments``: a segments folder of ``data_dir`` (``tlfd segment``) whose segments replace the
    dataset's own labels (:func:`learning.segmentation.io.with_segments`).

    ``features_from`` (with ``features``): a model folder trained with ``features`` on the same
    dataset (and segments), whose feature model is copied instead of trained again: training is
    deterministic, so it is the model this call would train with the same ``features_config``
    (which must then equal the copied model's, or be ``None``). Another policy on the same
    features (the GTI-like baseline beside the max-entropy policy) costs its own training only.
    """
    if perception not in PERCEPTIONS:
        raise ParameterError("perception", f"must be one of {', '.join(PERCEPTIONS)}, got {perception!r}")
    cls = policy_class(policy)
    if cls.needs_features and not features:
        raise UserError(f"the {policy} policy chooses from the video features: train them with it (features=True)")
    config = config if config is not None else cls.default_config()
    if features_from is not None and not features:
        raise UserError("features_from needs features=True (--features-from needs --features)")
    dataset = load_dataset(data_dir, task)
    if segments is not None:
        from learning.segmentation.io import read_header, with_segments

        dataset = with_segments(dataset, segments)
    out = Path(out_dir)
    _check_replaceable(out)
    data = training_data(dataset, config.test_fraction, config.split_seed, Path(data_dir))
    if segments is not None:
        data.info["segments"] = {"folder": str(Path(segments).resolve()), "method": read_header(Path(segments))["method"]}
    if report is not None:
        failed = data.info["failed_episodes_left_out"]
        report(f"{task}: training on {len(data.train)} episodes" +
               (f"; {failed} failed demonstration(s) left out" if failed else "; no failed demonstrations"))
    # Resolved, so that a link named by --out stays (the folder it points to is replaced) and `.` has a name.
    target = out.resolve()
    staging = target.with_name(f".{target.name}.tmp-{os.getpid()}")
    shutil.rmtree(staging, ignore_errors=True)  # left by a killed run that had this process id
    try:
        staging.mkdir(parents=True)
    except OSError as error:
        raise UserError(f"{out}: cannot write a model there ({error.strerror or error})") from None
    # The policy reports the files it wrote; the user is shown where they will be, not the staging folder.
    shown = None if report is None else (lambda line: report(line.replace(str(staging), str(out))))
    try:
        if perception == "srl":
            config = _train_srl(data, staging, config, perception_config, shown)
        if features and features_from is not None:
            data = dataclasses.replace(data, features=_copy_features(data, staging, features_config,
                                                                     Path(features_from), shown))
        elif features:
            data = dataclasses.replace(data, features=_train_features(data, staging, features_config, shown))
        cls.train(data, staging, config, shown)
        _replace_folder(staging, target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)  # gone already when the model took its place
    return out


def _train_srl(data: TrainingData, folder: Path, config: Any, perception_config: Any,
               report: Callable[[str], None] | None) -> Any:
    """Train the SRL into ``folder/perception``; returns ``config`` with the observation probabilities
    measured on the validation participants."""
    from learning.perception.configuration_srl import SrlConfig
    from learning.perception.modeling_srl import train_perception

    if not hasattr(config, "observation_confusion"):
        raise ParameterError("perception", "srl needs a policy with observation probabilities (the itbn policy)")
    srl = perception_config or SrlConfig()
    keys = sorted({split_key(e) for e in data.train})
    fit_groups, validation_groups = split_groups(keys, srl.validation_fraction, srl.seed)
    fit = [e for e in data.train if split_key(e) in set(fit_groups)]
    validation = [e for e in data.train if split_key(e) in set(validation_groups)]
    if report is not None:
        report(f"perception: training on {len(fit)} episodes of {', '.join(fit_groups)}; "
               f"validating on {len(validation)} of {', '.join(validation_groups)}")
    model = train_perception(fit, validation, data.dataset.fps, srl, report)
    model.save(folder / "perception")
    data.info["perception"] = {"kind": "srl", "train_groups": fit_groups, "validation_groups": validation_groups}
    return dataclasses.replace(config, observation_confusion=model.metrics["observation_model"])


def _train_features(data: TrainingData, folder: Path, config: Any, report: Callable[[str], None] | None) -> Any:
    """Train the video feature model into ``folder/features`` on every successful demonstration of
    the dataset, less its own held-out demonstrators; returns it, for the policy to fit itself on."""
    from learning.perception.modeling_itr import train_features

    target = folder / "features"
    target.mkdir()
    model = train_features(data.dataset.episodes, data.dataset.labels, config, report, pictures=target)
    model.save(target)
    data.info["features"] = {"kind": "itr", "split": model.record["split"]}
    return model


def _copy_features(data: TrainingData, folder: Path, config: Any, source: Path,
                   report: Callable[[str], None] | None) -> Any:
    """The feature model of the model folder ``source`` into ``folder/features``, after checking that
    it is the one :func:`_train_features` would train here: the same dataset (folder and seed),
    the same segments, the same configuration."""
    from learning.perception.configuration_itr import ItrConfig
    from learning.perception.modeling_itr import FeatureModel

    features = source / "features"
    if not (features / "features.json").is_file():
        raise UserError(f"{source}: no video features to take (train it with --features)")
    trained = read_json_object(source / "model.json", UserError).get("training", {})
    here = data.info
    for field in ("dataset", "dataset_seed", "segments"):
        if trained.get(field) != here.get(field):
            raise UserError(f"{source}: its features were trained on {field} {trained.get(field)!r}, "
                            f"not {here.get(field)!r}; train them again (--features without --features-from)")
    model = FeatureModel.load(features)
    wanted = config if config is not None else ItrConfig()
    if model.config.to_dict() != wanted.to_dict():
        raise UserError(f"{source}: its features' configuration is not the one asked for; "
                        "train them again (--features without --features-from)")
    shutil.copytree(features, folder / "features")
    data.info["features"] = {"kind": "itr", "split": model.record["split"], "from": str(source.resolve())}
    if report is not None:
        report(f"features: the feature model of {source} (the same dataset and configuration), not trained again")
    return model


def _check_replaceable(out: Path) -> None:
    """Refuse an ``out_dir`` whose replacement would delete something other than a model."""
    if not out.exists():
        return
    if not out.is_dir():
        raise UserError(f"{out}: exists and is not a directory")
    if not (out / "config.json").is_file() and any(out.iterdir()):
        raise UserError(f"{out}: a non-empty folder that is not a model (no config.json); training replaces "
                        "the model folder as a whole, so name a new or empty folder or an existing model")


def _replace_folder(new: Path, out: Path) -> None:
    """Put the folder ``new`` at ``out``, deleting the folder that was there."""
    if not out.exists():
        os.replace(new, out)
        return
    old = out.with_name(f".{out.name}.old-{os.getpid()}")
    shutil.rmtree(old, ignore_errors=True)
    # Two renames are not one atomic step: were the process killed between them, ``out`` would be
    # missing and the old model would lie in ``old``, whole.
    os.replace(out, old)
    try:
        os.replace(new, out)
    except BaseException:
        os.replace(old, out)
        raise
    shutil.rmtree(old)
