"""A greeting session in the simulator: the robot's gestures, the participant's behaviour, sound.

:class:`GreetingWorld` is the simulated room over time: it steps the physics, plays the
robot's keyframe gestures and utterances when an action starts, animates the participant
from its behaviour model (gaze, waves, idle motion, blinks), and mixes the sound track. It
does not decide anything: :func:`run_demonstration` drives it with the human operator (the
demonstrator), and the closed loop drives the same world with a learned policy.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import numpy as np

import sim  # noqa: F401  (selects MUJOCO_GL before mujoco is imported)
import mujoco

from formats.dataset import Segment
from formats.states import EpisodeStates, StateSchema
from sim.perturb import NO_PERTURBATION, Perturbation
from sim.rendering import SceneRenderer
from sim.states import StateRecorder
from sim.tasks.greeting import scene as scene_defs
from sim.tasks.greeting.protocol import (
    ACTORS, FidgetBout, Operator, Participant, ParticipantBehaviour, SessionPlan, action_duration,
    is_valid_response, utterance,
)
from sim.tasks.greeting.audio import (ROBOT_VOICE, RoomAcoustics, SoundTrack, Voice, greeting_words, synthesize,
                                      utterance_duration)
from sim.tasks.greeting.perturbations import BYSTANDER_BODY, bystander_position
from sim.tasks.joint_motion import load_motions

MOTIONS_DIR = Path(__file__).parent / "motions"  # the robot's keyframe gestures, as data
CONTROL_HZ = 100  # how often the gestures and the participant's servos get new targets
BLINK_S = 0.15


@dataclass
class GreetingConfig:
    """How a session is filmed and how long it may last."""

    fps: int = 15
    width: int = 640
    height: int = 480
    camera: str = scene_defs.HEAD_CAMERA
    depth_camera: str = scene_defs.DEPTH_CAMERA
    preset: str = "fast"
    max_prompts: int = 1
    render: bool = True
    tail_s: float = 0.8  # filmed after the last action ends
    max_duration_s: float = 45.0
    noise_level: float = 0.01  # background noise RMS; each session scales it by 0.5-2x


@dataclass
class RobotAction:
    label: str
    start_s: float
    end_s: float


@dataclass
class SessionRecord:
    """What a session produced: labelled intervals, the number of frames filmed, the sound track.

    The frames themselves are not kept: they went to :func:`run_demonstration`'s ``frame_sink``
    as they were rendered (or nowhere, without one).
    """

    segments: list[Segment]
    frame_count: int
    audio: SoundTrack
    duration_s: float
    actions: list[str]
    prompts: int
    response: tuple[float, float] | None
    states: EpisodeStates | None = None  # the robot's state at each frame, when asked for


# The second voice of the room's acoustic axis: an adult talking nearby (lower and louder than a child).
SECOND_VOICE = Voice(pitch_hz=125.0, formant_scale=0.92, breathiness=0.04, loudness=0.3)
SECOND_VOICE_WORDS = ("did you see the game last night", "we should order lunch soon", "i will call you back later",
                      "the bus was late again this morning", "can you pass me that folder")


def _acoustics(perturbation: Perturbation, participant: Participant) -> RoomAcoustics | None:
    """The room of the acoustic axes, or None (the room as it is) when both are off."""
    noise, reverb = perturbation.values.get("audio_noise"), perturbation.values.get("reverberation")
    if noise is None and reverb is None:
        return None
    # The participant's speech RMS: synthesize() scales every utterance to loudness / 2.
    return RoomAcoustics(speech_rms=participant.voice.loudness * 0.5,
                         snr_db=None if noise is None else noise["snr_db"],
                         rt60_s=0.0 if reverb is None else reverb["rt60_s"],
                         seed=(noise or reverb)["seed"])


def _add_second_voice(audio: SoundTrack, perturbation: Perturbation, participant: Participant,
                      duration_s: float) -> None:
    values = perturbation.values.get("second_voice")
    if not values or not values["utterances"]:
        return
    rng = np.random.default_rng([values["seed"], 3])
    gain = 10 ** (values["level_db"] / 20) * participant.voice.loudness / SECOND_VOICE.loudness
    for _ in range(values["utterances"]):
        words = SECOND_VOICE_WORDS[int(rng.integers(len(SECOND_VOICE_WORDS)))]
        audio.add(synthesize(words, SECOND_VOICE, rng) * gain, float(rng.uniform(0.0, duration_s)))


MURMURS = ("mm", "uh", "hmm", "oh")


def _add_murmurs(audio: SoundTrack, perturbation: Perturbation, participant: Participant, duration_s: float) -> None:
    """The participant's own short sounds that are no response (the idle axis), at random times."""
    values = perturbation.values.get("idle_behaviour")
    if not values or not values["murmurs"]:
        return
    rng = np.random.default_rng([values["seed"], 4])
    for _ in range(values["murmurs"]):
        murmur = synthesize(MURMURS[int(rng.integers(len(MURMURS)))], participant.voice, rng, float(rng.uniform(0.3, 0.7)))
        audio.add(murmur * float(10 ** (rng.uniform(-10.0, -4.0) / 20)), float(rng.uniform(0.0, duration_s)))


def fidget_bouts(perturbation: Perturbation, duration_s: float) -> tuple[FidgetBout, ...]:
    """The participant's hand fidgeting over a session of at most ``duration_s`` (the fidgeting
    axis): bouts at random times (exponential gaps at the axis's rate), each of one arm."""
    values = perturbation.values.get("fidgeting")
    if not values or values["rate_per_min"] <= 0:
        return ()
    rng = np.random.default_rng([values["seed"], 5])
    bouts, t = [], float(rng.exponential(60.0 / values["rate_per_min"]))
    while t < duration_s:
        bout = FidgetBout(t, values["duration_s"] * float(rng.uniform(0.7, 1.3)), str(rng.choice(["left", "right"])),
                          values["amplitude_rad"] * float(rng.uniform(0.7, 1.0)), float(rng.uniform(0.8, 2.0)))
        bouts.append(bout)
        t = bout.start_s + bout.duration_s + float(rng.exponential(60.0 / values["rate_per_min"]))
    return tuple(bouts)


class GreetingWorld:
    """The simulated room: NAO, one participant in one session, and the microphone."""

    def __init__(self, participant: Participant, plan: SessionPlan, rng: np.random.Generator,
                 config: GreetingConfig, layout_rng: np.random.Generator | None = None,
                 perturbation: Perturbation = NO_PERTURBATION):
        idle = perturbation.values.get("idle_behaviour")
        if idle:  # the participant between responses, as the idle axis makes them
            participant = replace(participant, gaze_habit=participant.gaze_habit * idle["look_share"],
                                  fidget=participant.fidget * idle["fidget"])
        self.participant, self.plan, self.config, self.rng = participant, plan, config, rng
        self.perturbation = perturbation
        appearance = scene_defs.sample_appearance(np.random.default_rng(participant.appearance_seed))
        if "body" in perturbation.values:
            appearance = replace(appearance, height_m=appearance.height_m * perturbation.value("body", "scale", 1.0))
        seat = perturbation.values.get("seat")
        spec = scene_defs.build_greeting_spec(layout_rng, appearance=appearance, seat_shift=(
            (seat["distance_m"], seat["lateral_m"], seat["yaw_rad"]) if seat else (0.0, 0.0, 0.0)))
        perturbation.edit_spec(spec)
        self.model = spec.compile()
        perturbation.edit_model(self.model)
        bystander = perturbation.values.get("bystander")
        self._bystander = (bystander, int(self.model.body_mocapid[self.model.body(BYSTANDER_BODY).id])) if bystander else None
        self._frames = 0
        self.data = mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key("home").id)
        mujoco.mj_forward(self.model, self.data)
        self.t = 0.0
        self.behaviour = ParticipantBehaviour(participant, plan, rng, perturbation.value("latency", "shift_s", 0.0),
                                              perturbation.value("latency", "duration", 1.0),
                                              fidget_bouts(perturbation, config.max_duration_s))
        self.audio = SoundTrack(config.max_duration_s + 5.0, config.noise_level * float(rng.uniform(0.5, 2.0)), rng,
                                _acoustics(perturbation, participant))
        _add_second_voice(self.audio, perturbation, participant, config.max_duration_s)
        _add_murmurs(self.audio, perturbation, participant, config.max_duration_s)
        self.actions: list[RobotAction] = []
        self._speech_added = False
        self._steps_per_control = max(1, int(round(1.0 / (CONTROL_HZ * self.model.opt.timestep))))

        home_ctrl = self.model.key("home").ctrl
        self._robot_home = {name: float(home_ctrl[self.model.actuator(name).id]) for name in scene_defs.ROBOT_ACTUATORS}
        self._robot_ctrl_ids = np.array([self.model.actuator(n).id for n in scene_defs.ROBOT_ACTUATORS])
        self._gestures = load_motions(MOTIONS_DIR / "nao_greeting.json", self._robot_home)
        self._participant_home = {n: float(home_ctrl[self.model.actuator(n).id]) for n in scene_defs.PARTICIPANT_ACTUATORS}
        # The home pose has the participant looking at the robot's head camera.
        prefix = scene_defs.PARTICIPANT_PREFIX
        self._gaze_yaw = self._participant_home[prefix + "neck_yaw"]
        self._gaze_pitch = self._participant_home[prefix + "neck_pitch"]
        self._eye_geoms = [self.model.geom(scene_defs.PARTICIPANT_PREFIX + g).id
                           for g in ("left_eye", "right_eye", "left_iris", "right_iris")]
        self._eye_rgba = self.model.geom_rgba[self._eye_geoms].copy()
        self._skin_rgba = np.array(appearance.skin_rgba, dtype=float)
        self._blinks = np.cumsum(rng.uniform(2.0, 5.0, size=int(config.max_duration_s / 2) + 2))
        self._renderer = SceneRenderer(self.model, config.width, config.height, config.preset) if config.render else None

    # -- the robot ---------------------------------------------------------------------------
    @property
    def current_action(self) -> RobotAction | None:
        if self.actions and self.actions[-1].end_s > self.t:
            return self.actions[-1]
        return None

    def start_action(self, label: str) -> RobotAction:
        """Start a robot action now: its gesture and its utterance; returns its interval."""
        if self.current_action is not None:
            raise RuntimeError(f"cannot start {label!r} while {self.current_action.label!r} is running")
        duration = action_duration(label, self.participant.name, self.rng)
        action = RobotAction(label, self.t, self.t + duration)
        self.actions.append(action)
        words = utterance(label, self.participant.name)
        speech_s = min(utterance_duration(words), duration - 0.3)
        self.audio.add(synthesize(words, ROBOT_VOICE, self.rng, speech_s), self.t + 0.15)
        return action

    def _robot_targets(self) -> np.ndarray:
        action = self.current_action
        if action is None:
            return np.array(list(self._robot_home.values()))
        phase = (self.t - action.start_s) / (action.end_s - action.start_s)
        return self._gestures[action.label].at(phase)

    # -- the participant ---------------------------------------------------------------------
    def _participant_targets(self) -> dict[str, float]:
        p, state = self.participant, self.behaviour.state(self.t)
        prefix = scene_defs.PARTICIPANT_PREFIX
        targets = dict(self._participant_home)
        # Looking at the robot the offset is small idle motion; looking away it turns the head.
        targets[prefix + "neck_yaw"] = self._gaze_yaw + state.head_yaw_offset
        targets[prefix + "neck_pitch"] = self._gaze_pitch + (0.0 if state.looking_at_robot else 0.12)
        if self.behaviour.fidget_bouts:
            for joint, offset in self.behaviour.hand_offsets(self.t).items():
                targets[prefix + joint] += offset
        if state.waving:
            side = p.wave_arm
            swing = p.wave_amplitude * np.sin(2 * np.pi * p.wave_hz * (self.t - self.behaviour.response_start))
            # Upper arm out and up to the side, turned about its length so that the elbow
            # swings the upright forearm from side to side.
            targets[f"{prefix}{side}_shoulder_pitch"] = 0.3
            targets[f"{prefix}{side}_shoulder_roll"] = 1.3
            targets[f"{prefix}{side}_shoulder_yaw"] = -1.5
            targets[f"{prefix}{side}_elbow"] = 1.4 + swing
        if state.speaking and not self._speech_added:
            self._speech_added = True
            # The participant talks through the response, as the ground truth's speech event
            # says: a greeting at conversational pace, as many syllables as the response holds.
            start, end = self.behaviour.response_start + 0.1, self.behaviour.response_end
            self.audio.add(synthesize(greeting_words(end - start), p.voice, self.rng, end - start), start)
        return targets

    def _blink(self) -> None:
        closed = bool(np.any((self._blinks <= self.t) & (self.t < self._blinks + BLINK_S)))
        self.model.geom_rgba[self._eye_geoms] = self._skin_rgba if closed else self._eye_rgba

    # -- time ----------------------------------------------------------------------------------
    def advance(self, seconds: float) -> None:
        """Step the simulation ``seconds`` forward, updating the servo targets at CONTROL_HZ."""
        end = self.t + seconds
        dt = self.model.opt.timestep
        ctrl_ids = self._robot_ctrl_ids
        while self.t < end - 1e-9:
            action = self.current_action
            self.data.ctrl[ctrl_ids] = self._robot_targets()
            for name, value in self._participant_targets().items():
                self.data.ctrl[self.model.actuator(name).id] = value
            if self._bystander is not None:
                self.data.mocap_pos[self._bystander[1]] = bystander_position(self._bystander[0], self.t)
            for _ in range(self._steps_per_control):
                mujoco.mj_step(self.model, self.data)
            self.t = round(self.t + self._steps_per_control * dt, 9)
            if action is not None and self.current_action is None:
                self.behaviour.robot_action_ended(action.label, action.end_s)

    def render(self) -> np.ndarray:
        self._blink()
        frame = self.perturbation.frame(self._renderer.rgb(self.data, self.config.camera), self._frames)
        self._frames += 1
        return frame

    def render_depth(self) -> np.ndarray:
        """The depth camera's frame now: uint16 millimetres, ``(height, width)`` (0 m to 65.5 m)."""
        metres = self._renderer.depth(self.data, self.config.depth_camera)
        return np.round(np.clip(metres, 0.0, 65.535) * 1000).astype(np.uint16)

    def head_box(self) -> tuple[int, int, int, int]:
        """Where the participant's face and head are in the head camera's frame (see
        :func:`sim.tasks.greeting.scene.head_box`)."""
        return scene_defs.head_box(self.model, self.data, self.config.camera, self.config.width, self.config.height)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()


def run_demonstration(participant: Participant, plan: SessionPlan, rng: np.random.Generator,
                      config: GreetingConfig, layout_rng: np.random.Generator | None = None,
                      frame_sink: Callable[[np.ndarray], None] | None = None,
                      depth_sink: Callable[[np.ndarray], None] | None = None,
                      head_box_sink: Callable[[tuple[int, int, int, int]], None] | None = None,
                      perturbation: Perturbation = NO_PERTURBATION,
                      states: StateSchema | None = None) -> SessionRecord:
    """One session driven by the human operator (the demonstrator), filmed at ``config.fps``.

    Frames go to ``frame_sink`` as they are rendered (a video writer, say) and are never kept,
    so memory does not grow with the session; without a sink they are only counted
    (``SessionRecord.frame_count``). ``config.render=False`` skips rendering altogether. With
    ``depth_sink`` the depth camera's frame of each instant goes there too, and with
    ``head_box_sink`` the head's box in the head camera's frame (:meth:`GreetingWorld.head_box`).
    ``perturbation`` makes the room harder (:mod:`sim.tasks.greeting.perturbations`). With
    ``states``, the robot's state of each frame is kept (``SessionRecord.states``).
    """
    world = GreetingWorld(participant, plan, rng, config, layout_rng, perturbation)
    recorder = StateRecorder(world.model, states) if states is not None else None
    operator = Operator(config.max_prompts, rng)
    frame_count = 0
    frame_dt = 1.0 / config.fps
    next_action_at = operator.first_action_time()
    ended_at: float | None = None
    last_action: RobotAction | None = None
    try:
        k = 0
        while True:
            t_frame = k * frame_dt
            world.advance(max(0.0, t_frame - world.t))
            if config.render:
                frame = world.render()
                if frame_sink is not None:
                    frame_sink(frame)
                if depth_sink is not None:
                    depth_sink(world.render_depth())
                if head_box_sink is not None:
                    head_box_sink(world.head_box())
                if recorder is not None:
                    recorder.record(world.data)
                frame_count += 1
            k += 1
            running = world.current_action
            if last_action is not None and running is None and last_action.end_s <= world.t:
                operator.action_ended(last_action.label, last_action.end_s)
                if last_action.label in ("reward", "abort") and ended_at is None:
                    ended_at = last_action.end_s
                last_action = None
            if ended_at is not None:
                if world.t >= ended_at + config.tail_s:
                    break
                continue
            if world.t >= config.max_duration_s:
                raise RuntimeError(f"session of {participant.participant_id} did not end within "
                                   f"{config.max_duration_s} s")
            if running is None and last_action is None:
                decision = "sd" if not world.actions and world.t >= next_action_at else None
                if world.actions:
                    seen = plan.compliant and is_valid_response(plan.modalities) and \
                        world.behaviour.response_start is not None and world.t >= world.behaviour.response_start
                    over = world.behaviour.response_end is not None and world.t >= world.behaviour.response_end
                    decision = operator.decide(world.t, seen, over)
                if decision is not None:
                    last_action = world.start_action(decision)
    finally:
        world.close()

    duration = world.t
    segments = [Segment.from_times(a.label, ACTORS[a.label], a.start_s, a.end_s, config.fps) for a in world.actions]
    response = None
    b = world.behaviour
    if b.response_start is not None and b.response_start < duration:
        response = (b.response_start, min(b.response_end, duration))
        segments.append(Segment.from_times("response", "human", *response, config.fps))
    segments.sort(key=lambda s: (s.start_s, s.label))
    world.audio.trim(duration)
    return SessionRecord(segments, frame_count, world.audio, duration, [a.label for a in world.actions],
                         operator.prompts_given, response, recorder.states() if recorder is not None else None)
