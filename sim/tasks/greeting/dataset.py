"""``tlfd generate greeting``: a study of simulated greeting sessions on disk.

The seed study (TR-LfD) had 6 participants with 18 sessions each, 12 compliant and 6 not,
filmed by the robot's head camera at 640x480 and 15 fps with its microphone. Sessions are
spread over the participants in turn (episode ``i`` belongs to participant ``i % P``); each
participant's sessions have the study's balance of response combinations.

That balance is planned for the whole study at once (:meth:`GreetingStudy.design`), so episode
``i`` of a dataset of 8 is not episode ``i`` of one of 10: a rerun into a dataset's folder must ask
for the same ``--episodes`` (and every other setting), and a different one is refused
(:mod:`sim.generation`). A rerun with the same arguments completes an interrupted run.
"""

from __future__ import annotations

from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from formats.atomic import write_json_atomic
from formats.dataset import DatasetHeader
from formats.errors import UserError
from formats.states import STATES_FILE, StateSchema, write_states
from parallel.executors import Executor
from sim.generation import generate
from sim.perturb import NO_PERTURBATION_SPEC, PerturbSpec, sample
from sim.tasks.greeting.protocol import ACTORS, LABELS, ROBOT_ACTIONS, Participant, SessionPlan, plan_sessions, sample_participants
from sim.tasks.greeting.audio import SAMPLE_RATE
from sim.tasks.greeting.scene import ROBOT_ACTUATORS, ROBOT_JOINTS
from sim.tasks.greeting.session import GreetingConfig, run_demonstration
from sim.depth import DepthWriter
from sim.video import VideoWriter

STUDY_COMPLIANT_SHARE = 12 / 18
# NAO's state columns: every joint (RHipYawPitch follows LHipYawPitch and has no servo), every servo.
ROBOT_STATES = StateSchema(ROBOT_JOINTS, ROBOT_ACTUATORS, robot="nao")


@dataclass(frozen=True)
class GreetingStudy:
    """Who takes part and what each session will be; fixed by the seed before any episode runs."""

    participants: tuple[Participant, ...]
    plans: tuple[SessionPlan, ...]  # one per episode

    @staticmethod
    def design(episodes: int, participants: int, seed: int, max_prompts: int,
               compliant_share: float = STUDY_COMPLIANT_SHARE) -> "GreetingStudy":
        if participants < 1 or episodes < 1:
            raise UserError("--episodes and --participants must be at least 1")
        if not 0.0 <= compliant_share <= 1.0:
            raise UserError(f"--compliant-share must be in [0, 1], got {compliant_share}")
        rng = np.random.default_rng(np.random.SeedSequence([seed, 0x57D1]))
        people = sample_participants(participants, rng)
        per_person = [list(range(p, episodes, participants)) for p in range(participants)]
        plans: list[SessionPlan | None] = [None] * episodes
        for p, indices in enumerate(per_person):
            compliant = int(round(len(indices) * compliant_share))
            for index, plan in zip(indices, plan_sessions(len(indices), compliant, max_prompts, rng)):
                plans[index] = plan
        return GreetingStudy(tuple(people), tuple(plans))  # type: ignore[arg-type]


@dataclass(frozen=True)
class GreetingEpisode:
    """Makes one episode's files (a picklable callable, so worker processes can run it)."""

    study: GreetingStudy
    config: GreetingConfig
    depth: bool = False  # also write the depth camera's stream and the head's box in each frame
    perturb: PerturbSpec = NO_PERTURBATION_SPEC  # --perturb: each episode draws its values from its seed

    def __call__(self, index: int, seed_seq: np.random.SeedSequence, folder: Path) -> dict[str, Any]:
        participant = self.study.participants[index % len(self.study.participants)]
        plan = self.study.plans[index]
        behaviour_seq, layout_seq = seed_seq.spawn(2)
        rng, layout_rng = np.random.default_rng(behaviour_seq), np.random.default_rng(layout_seq)
        boxes: list[tuple[int, int, int, int]] = []
        cfg = self.config
        perturbation = sample("greeting", self.perturb, seed_seq)
        with VideoWriter(folder / "video.mp4", cfg.fps, cfg.width, cfg.height) as video, \
                (DepthWriter(folder / "depth.npz", cfg.width, cfg.height) if self.depth else nullcontext()) as depth:
            record = run_demonstration(participant, plan, rng, cfg, layout_rng, frame_sink=video.write,
                                       depth_sink=None if depth is None else depth.write,
                                       head_box_sink=boxes.append if self.depth else None, perturbation=perturbation,
                                       states=ROBOT_STATES)
        if self.depth:
            # The head camera's projection of the participant's head: the DRQN's face crop reads it
            # as data, since opencv's wheel here ships no face detector model.
            write_json_atomic(folder / "head_boxes.json", {"camera": cfg.camera, "format": "left top right bottom",
                                                          "boxes": [list(b) for b in boxes]})
        record.audio.write_wav(folder / "audio.wav")
        write_states(folder / STATES_FILE, record.states)
        write_json_atomic(folder / "segments.json", [s.to_json() for s in record.segments])
        gaze = "gaze" in plan.modalities
        return {
            "seed": int(seed_seq.generate_state(1)[0]),
            "participant": participant.participant_id,
            "participant_identity": participant.to_json(),
            "compliant": plan.compliant,
            # What the participant did: a valid response's modalities, ["gaze"] for a participant who
            # only looked, [] for one who did nothing (the rows of the study's Table I).
            "response_modalities": list(plan.modalities),
            "gaze": gaze,
            "responded_to": None if not plan.compliant else ("sd" if plan.respond_to == 0 else f"prompt {plan.respond_to}"),
            "non_compliant_style": plan.non_compliant_style or None,
            "prompts": record.prompts,
            "max_prompts": self.config.max_prompts,
            "actions": record.actions,
            "success": True,  # the operator follows the protocol by construction; tests check it
            "duration_s": round(record.duration_s, 6),
            "frames": record.frame_count,
            "audio": {"file": "audio.wav", "sample_rate": SAMPLE_RATE},
            "video": "video.mp4",
            "depth": "depth.npz" if self.depth else None,
            "head_boxes": "head_boxes.json" if self.depth else None,
            "states": STATES_FILE,
            **({"perturbation": perturbation.to_json()} if perturbation.active else {}),
        }


def generate_greeting(out: str | Path, episodes: int, participants: int, seed: int = 0, workers: int = 1,
                      fps: int = 15, width: int = 640, height: int = 480, max_prompts: int = 1,
                      compliant_share: float = STUDY_COMPLIANT_SHARE, preset: str = "fast",
                      progress: bool = True, executor: Executor | None = None,
                      depth: bool = False, successful: bool = False,
                      perturb: PerturbSpec = NO_PERTURBATION_SPEC) -> list[dict[str, Any]]:
    """Generate (or complete) a greeting dataset at ``out``; returns every episode's meta.

    The sessions run on ``executor`` (default: ``workers`` local processes). ``depth`` also
    writes each episode's ``depth.npz`` (the depth camera to the robot's left, uint16 millimetres,
    one frame per video frame) and ``head_boxes.json`` (the participant's head in each video frame).
    ``successful``: ``episodes`` counts the successful sessions (``dataset.json`` says so); every
    session succeeds (the operator follows the protocol), so none is added to the study's plan.
    ``perturb`` (:mod:`sim.perturb`) makes a harder room; ``dataset.json`` records it when any
    axis is on, and each episode's ``meta.json`` its values."""
    if max_prompts < 0:
        raise UserError(f"--max-prompts must be >= 0, got {max_prompts}")
    if fps < 1:
        raise UserError(f"--fps must be at least 1, got {fps}")
    config = GreetingConfig(fps=fps, width=width, height=height, max_prompts=max_prompts, preset=preset)
    from sim.rendering import check_size
    from sim.scenes import load_scene

    check_size(load_scene("greeting").model, width, height)
    study = GreetingStudy.design(episodes, participants, seed, max_prompts, compliant_share)
    header = DatasetHeader(
        task="greeting", labels=LABELS, actors=ACTORS, fps=fps, width=width, height=height, group_by="participant",
        # Prompts repeat up to --max-prompts; a person may answer while the robot still speaks.
        may_repeat=("prompt",), may_overlap=tuple(("response", a) for a in ROBOT_ACTIONS),
        cameras=(config.camera, config.depth_camera) if depth else (config.camera,), render_preset=preset, seed=seed, episodes=episodes,
        successful=episodes if successful else None, states=ROBOT_STATES,
        extra={"participants": participants, "max_prompts": max_prompts, "compliant_share": compliant_share,
               "audio_sample_rate": SAMPLE_RATE, "depth": depth,
               **({"depth_camera": config.depth_camera} if depth else {}),
               **({"perturb": perturb.to_json()} if perturb.active else {})},
    )
    return generate(header, out, GreetingEpisode(study, config, depth, perturb), workers=workers, progress=progress,
                    executor=executor)
