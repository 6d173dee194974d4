"""``tlfd train`` and ``tlfd evaluate``: learn a policy from a dataset, replay held-out sessions."""

from __future__ import annotations

import argparse
from pathlib import Path

from execution.commands.arguments import (add_executor_arguments, executor_asked, executor_from, non_negative_int,
                                          output_dir, positive_int)


def register(subparsers) -> None:
    from learning.evaluate import OBSERVATION_MODES
    from learning.policies.factory import DEFAULT_POLICY, POLICY_CLASSES
    from sim.tasks import tasks

    names = sorted(tasks())
    train = subparsers.add_parser(
        "train",
        help="learn the temporal structure (ITBN) and policy of a task from a dataset",
        description="Learn an ITBN-RM (structure by BIC hill climbing, parameters, learned waits) from the "
                    "labels of a dataset's training participants, and save it with a picture of its structure.",
    )
    train.add_argument("task", choices=names, help="the task of the dataset")
    train.add_argument("--policy", choices=sorted(POLICY_CLASSES), default=None,
                       help=f"the kind of policy to learn (default {DEFAULT_POLICY}: TR-LfD's ITBN-RM; with --features: "
                            "maxent, the MSS paper's feature-constrained max-entropy policy; bc: its behaviour-cloning "
                            "baseline)")
    train.add_argument("--top-features", type=positive_int, default=None, metavar="N",
                       help="maxent and bc: the policy reads the top N ranked features (default 30)")
    train.add_argument("--data", type=Path, required=True, help="the dataset directory (with dataset.json)")
    train.add_argument("--out", type=output_dir, required=True, help="the model directory to write")
    train.add_argument("--segments", type=Path, default=None, metavar="S",
                       help="learn from the segments in S (a folder tlfd segment wrote from --data) instead of the "
                            "dataset's own labels")
    train.add_argument("--perception", choices=("none", "srl"), default="none",
                       help="srl: also train TR-LfD's window classifiers (optical flow and audio CNN-LSTMs) from "
                            "the dataset's videos and sound, for --observer learned (default none)")
    train.add_argument("--features", action="store_true",
                       help="tea: also learn the MSS paper's temporally grounded features from the dataset's video "
                            "(a backbone CNN, ITR graphs, an R-GCN, erasure and spatial rankings) into MODEL/features")
    train.add_argument("--features-config", type=Path, default=None,
                       help="with --features: a JSON file of ItrConfig fields to use instead of the defaults")
    train.add_argument("--features-from", type=Path, default=None, metavar="MODEL",
                       help="with --features: copy the feature model of MODEL (trained with --features on the same "
                            "dataset and configuration) instead of training it again; another policy on the same "
                            "features then costs its own training only")
    train.add_argument("--estimator", choices=("mle", "bdeu"), default=None,
                       help="parameter estimator: maximum likelihood or a BDeu prior (default: the config's, mle)")
    train.add_argument("--config", type=Path, default=None,
                       help="a JSON file of the policy's configuration fields (ItbnConfig for itbn) to use "
                            "instead of the defaults")
    train.set_defaults(func=run_train)

    evaluate = subparsers.add_parser(
        "evaluate",
        help="replay held-out sessions under a trained model; report session and action accuracy",
        description="Replay each test session as a stream of observation windows and report session-level "
                    "accuracy and the accuracy of each atomic action (metrics.json and a table).",
    )
    evaluate.add_argument("task", choices=names, help="the task of the model and the dataset")
    evaluate.add_argument("--model", type=Path, required=True, help="the model directory written by tlfd train")
    evaluate.add_argument("--data", type=Path, default=None,
                          help="the dataset directory to replay (needed by every mode but --stress)")
    evaluate.add_argument("--observations", choices=OBSERVATION_MODES, default="oracle",
                          help="window observations from the labels exactly, or through a confusion matrix "
                               "(default oracle)")
    evaluate.add_argument("--confusion", type=Path, default=None,
                          help="JSON confusion matrix {true: {observed: p}} over ROBOT, HUMAN, NULL for noisy "
                               "observations (default: about 5%% of windows wrong)")
    evaluate.add_argument("--seed", type=non_negative_int, default=0, help="seed of the noisy observations, or with --stress of the rollouts (default 0)")
    evaluate.add_argument("--split", choices=("test", "all"), default="test",
                          help="test: the participants the model held out; all: every episode (default test)")
    evaluate.add_argument("--inference", choices=("fast", "pgmpy"), default="fast",
                          help="compiled tables or pgmpy's variable elimination (default fast)")
    evaluate.add_argument("--out", type=output_dir, default=None,
                          help="where to write metrics.json (default MODEL/eval-<observations>; "
                               "MODEL/eval-loo with --loo, MODEL/eval-decisions for a DRQN)")
    evaluate.add_argument("--frame-loss", type=float, default=None, metavar="F",
                          help="tea, a model trained with --features: score its max-entropy and BC policies' next "
                               "sub-task choices on the held-out demonstrators, with the fraction F of each "
                               "segment's frames removed (half from its start, half from its end)")
    evaluate.add_argument("--experiments", action="store_true",
                          help="tea, a model trained with --features: the MSS paper's experiments (Fig. 4a, 4b, 5, "
                               "Table I) into MODEL/eval-experiments")
    evaluate.add_argument("--loo", action="store_true",
                          help="leave-one-participant-out (a DRQN model): train one DRQN per participant with "
                               "the model's configuration on everyone else, score its actions against the "
                               "demonstrator's at that participant's decision points; resumes fold by fold")
    evaluate.add_argument("--folds", type=positive_int, default=None,
                          help="with --loo: only the first K participants (sorted) as folds, for a quick look")
    evaluate.add_argument("--stress", action="store_true",
                          help="closed-loop rollouts of the model at each perturbation axis and level and with every "
                               "axis at once (tlfd perturb list TASK), into OUT/cells/<cell>/; writes OUT/stress.json "
                               "and OUT/stress.md (each cell's successes, pc_success and Wilson 95%% interval); resumes")
    evaluate.add_argument("--stress-levels", default="1,2,3", metavar="L,L",
                          help="with --stress: the levels (default 1,2,3)")
    evaluate.add_argument("--stress-axes", default=None, metavar="AXIS,AXIS",
                          help="with --stress: only these axes (default: every axis of the task)")
    evaluate.add_argument("--stress-held-out", action="store_true",
                          help="with --stress: refuse any cell inside the model's training range (an axis at or "
                               "below the level of the --perturb its data was generated with, model.json's "
                               "training.perturb), so that the table holds unseen levels only")
    evaluate.add_argument("--episodes", type=positive_int, default=10,
                          help="with --stress: rollouts a cell (default 10)")
    evaluate.add_argument("--observer", choices=("oracle", "noisy", "learned"), default="learned",
                          help="with --stress: the rollouts' observer (default learned; oracle is the yardstick)")
    evaluate.add_argument("--observer-model", type=Path, default=None,
                          help="with --stress and --observer learned: the folder of the perception to watch with "
                               "(default: the model's own, tlfd train --perception srl)")
    evaluate.add_argument("--no-render", dest="render", action="store_false",
                          help="with --stress and an oracle observer: no camera (faster; the oracle reads the "
                               "ground truth)")
    evaluate.add_argument("--width", type=positive_int, default=None, help="with --stress: the camera's width")
    evaluate.add_argument("--height", type=positive_int, default=None, help="with --stress: the camera's height")
    add_executor_arguments(evaluate, "the figures are",
                           jobs="the folds (--loo), sweep cells (--experiments) or rollouts (--stress)")
    evaluate.set_defaults(func=run_evaluate)


def run_train(args: argparse.Namespace) -> int:
    from formats.errors import UserError
    from learning.policies.factory import policy_class
    from learning.train import train_model

    from learning.policies.factory import DEFAULT_POLICY

    if args.policy is None:
        args.policy = "maxent" if args.features else DEFAULT_POLICY
    cls = policy_class(args.policy)
    config = cls.load_config(args.config) if args.config is not None else cls.default_config()
    if args.top_features is not None:
        if not hasattr(config, "top_features"):
            raise UserError(f"--top-features does not apply to --policy {args.policy}")
        config.top_features = args.top_features
    if args.estimator is not None:
        if not hasattr(config, "estimator"):
            raise UserError(f"--estimator does not apply to --policy {args.policy}")
        config.estimator = args.estimator
    features_config = None
    if args.features_config is not None:
        if not args.features:
            raise UserError("--features-config needs --features")
        from learning.perception.configuration_itr import ItrConfig

        features_config = ItrConfig.load(args.features_config)
    if policy_class(args.policy).needs_features and not args.features:
        raise UserError(f"--policy {args.policy} chooses from the video features: add --features")
    train_model(args.task, args.data, args.out, config, report=print, policy=args.policy,
                perception=args.perception, features=args.features, features_config=features_config,
                segments=args.segments, features_from=args.features_from)
    return 0


def run_evaluate(args: argparse.Namespace) -> int:
    from formats.errors import UserError
    from learning.evaluate import evaluate
    from learning.policies.factory import model_type

    if args.folds is not None and not args.loo:
        raise UserError("--folds goes with --loo")
    if args.stress:
        return _evaluate_stress(args)
    if args.data is None:
        raise UserError("--data is needed (the dataset to replay); only --stress runs without one")
    if executor_asked(args) and not (args.loo or args.experiments):
        raise UserError("--executor, --workers and --address run the folds of --loo or the cells of --experiments")
    if args.frame_loss is not None or args.experiments:
        return _evaluate_features(args)
    kind = model_type(args.model)
    if args.loo and kind != "drqn":
        raise UserError(f"{args.model}: --loo evaluates a DRQN (a model trained with --policy drqn), not a {kind} model")
    if kind == "drqn":
        from learning.policies.drqn.loo import held_out_decisions, leave_one_participant_out

        if args.loo:
            leave_one_participant_out(args.model, args.data, args.folds, args.out, report=print,
                                      executor=executor_from(args))
        else:
            held_out_decisions(args.model, args.data, args.split, args.out, report=print)
        return 0

    evaluate(args.model, args.data, observations=args.observations, seed=args.seed,
             confusion_path=args.confusion, split=args.split, task=args.task, inference=args.inference,
             out_dir=args.out, report=print)
    return 0


def _evaluate_features(args: argparse.Namespace) -> int:
    """``evaluate TASK --frame-loss F`` and ``--experiments``: the feature policies, offline."""
    from formats.errors import UserError
    from learning.policies.feature_evaluation import evaluate_features

    if args.frame_loss is not None and not 0 <= args.frame_loss < 1:
        raise UserError(f"--frame-loss must be in [0, 1), got {args.frame_loss}")
    if not (args.model / "features" / "features.json").is_file():
        raise UserError(f"{args.model}: no video features (train it with `tlfd train {args.task} --features`)")
    evaluate_features(args.model, args.data, args.task, frame_loss=args.frame_loss, experiments=args.experiments,
                      out_dir=args.out, executor=executor_from(args) if args.experiments else None, report=print)
    return 0


def _evaluate_stress(args: argparse.Namespace) -> int:
    """``evaluate TASK --stress``: the model's closed loop at every perturbation axis and level."""
    from formats.errors import UserError
    from execution.stress import stress

    try:
        levels = [int(level) for level in args.stress_levels.split(",")]
    except ValueError:
        raise UserError(f"--stress-levels must be levels 1-3 separated by commas, got {args.stress_levels!r}") from None
    axes = [axis.strip() for axis in args.stress_axes.split(",")] if args.stress_axes else None
    out = args.out if args.out is not None else args.model / "eval-stress"
    stress(args.task, args.model, out, episodes=args.episodes, seed=args.seed, levels=levels, axes=axes,
           observer=args.observer, report=print, executor=executor_from(args), width=args.width,
           height=args.height, render=args.render, observer_model=args.observer_model, progress=True,
           held_out=args.stress_held_out)
    return 0
