"""The greeting's own pictures for ``docs/perturb`` (:mod:`sim.perturb_pictures`): the axes a still
cannot show (the bystander passing, the participant's size, a hand fidgeting, the sound's axes as
spectrograms)."""

from __future__ import annotations

import cv2
import mujoco
import numpy as np
from scipy.signal import spectrogram

from sim.perturb import parse_spec, sample
from sim.rendering import SceneRenderer
from sim.tasks.greeting.audio import SAMPLE_RATE
from sim.tasks.greeting.dataset import GreetingStudy
from sim.tasks.greeting.perturbations import BYSTANDER_BODY, bystander_position
from sim.tasks.greeting.scene import HEAD_CAMERA
from sim.tasks.greeting.session import GreetingConfig, GreetingWorld, run_demonstration


def _world(text: str, seed: int, render: bool = False):
    perturbation = sample("greeting", parse_spec("greeting", text), np.random.SeedSequence(seed))
    study = GreetingStudy.design(1, 1, seed, 1)
    return GreetingWorld(study.participants[0], study.plans[0], np.random.default_rng(seed),
                         GreetingConfig(render=render), np.random.default_rng(seed), perturbation), perturbation


def _head_camera(world, size: tuple[int, int], camera: str = HEAD_CAMERA) -> np.ndarray:
    with SceneRenderer(world.model, *size, "full") as renderer:
        return renderer.rgb(world.data, camera)


def bystander_picture(seed: int, size: tuple[int, int]) -> np.ndarray:
    """The head camera's frame with the level-3 bystander halfway along the back wall (docs/perturb)."""
    world, perturbation = _world("bystander=3", seed)
    values = perturbation.values["bystander"]
    body = world.model.body_mocapid[world.model.body(BYSTANDER_BODY).id]
    world.data.mocap_pos[body] = bystander_position(values, values["first_s"] + 2.0 / values["speed_m_s"])
    mujoco.mj_forward(world.model, world.data)
    return _head_camera(world, size)


def body_picture(seed: int, size: tuple[int, int]) -> np.ndarray:
    return _head_camera(_world("body=3", seed)[0], size)


def seat_picture(seed: int, size: tuple[int, int]) -> np.ndarray:
    return _head_camera(_world("seat=3", seed)[0], size)


def fidgeting_picture(seed: int, size: tuple[int, int]) -> np.ndarray:
    """The side camera's frame at the height of the level-3 fidgeting's first bout, beside the same
    instant without the axis (docs/perturb; the head camera sees the hands at its lower edge)."""
    worlds = [_world(text, seed)[0] for text in ("fidgeting=0", "fidgeting=3")]
    bout = worlds[1].behaviour.fidget_bouts[0]
    halves = []
    for world in worlds:
        world.advance(bout.start_s + 0.4 * bout.duration_s)  # the swing at its widest, the servos behind it
        # The middle half of each frame, where the participant sits.
        halves.append(_head_camera(world, size, "side")[:, size[0] // 4: size[0] // 4 + size[0] // 2])
    return np.concatenate(halves, axis=1)


def sound_picture(axis: str):
    """A spectrogram (0-4 kHz) of a session's sound as it is, beside the same session's at ``axis=3``."""

    def picture(seed: int, size: tuple[int, int]) -> np.ndarray:
        study = GreetingStudy.design(4, 1, seed, 1)
        plan = next(p for p in study.plans if p.compliant and "speech" in p.modalities)
        halves = []
        for text in ("", f"{axis}=3"):
            perturbation = sample("greeting", parse_spec("greeting", text), np.random.SeedSequence(seed))
            record = run_demonstration(study.participants[0], plan, np.random.default_rng(seed),
                                       GreetingConfig(render=False), np.random.default_rng(seed),
                                       perturbation=perturbation)
            _, _, power = spectrogram(record.audio.samples, fs=SAMPLE_RATE, nperseg=512, noverlap=384)
            level = 10 * np.log10(power[: power.shape[0] // 2] + 1e-10)
            scaled = np.clip((level + 100) / 70, 0, 1)[::-1]
            image = cv2.applyColorMap((scaled * 255).astype(np.uint8), cv2.COLORMAP_VIRIDIS)[..., ::-1]
            halves.append(cv2.resize(image, (size[0] // 2, size[1]), interpolation=cv2.INTER_AREA))
        return np.concatenate(halves, axis=1)

    return picture


PICTURES = {"bystander": bystander_picture, "body": body_picture, "seat": seat_picture, "fidgeting": fidgeting_picture,
            **{axis: sound_picture(axis) for axis in ("audio_noise", "reverberation", "second_voice")}}
