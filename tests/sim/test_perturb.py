"""Perturbations (``--perturb``): the spec and its file, level 0 as without it, determinism, what
each axis changes at level 3 (measured), the records in meta.json, and what validate refuses."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from execution.cli import main
from formats.errors import UserError
from sim.perturb import Perturbation, parse_spec, sample, task_axes
from sim.stills import render_still

TASKS = ("tea", "greeting")


def _files(root):
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and p.name != ".lock"}  # the lock file holds its writer's pid


# -- the spec ---------------------------------------------------------------------------------

def test_all_with_overrides_sets_every_axis_and_level_zero_is_off():
    spec = parse_spec("greeting", "all=2,audio_noise=0,camera=3")
    names = {axis.name for axis in task_axes("greeting")}
    assert set(spec.levels) == names - {"audio_noise"}
    assert spec.levels["camera"] == 3 and spec.levels["lighting"] == 2
    assert not parse_spec("tea", "all=0").active and parse_spec("tea", "all=0").text == ""
    assert parse_spec("tea", "blur=1,camera=2").text == parse_spec("tea", "camera=2,blur=1").text


@pytest.mark.parametrize("text, message", [
    ("colour=1", "unknown axis 'colour' for tea"),
    ("all=4", "--perturb all: the level must be 0-3, got 4"),
    ("blur=-1", "--perturb blur: the level must be 0-3, got -1"),
    ("blur", "'blur' is not AXIS=LEVEL"),
    ("blur=high", "the level must be an integer 0-3, got 'high'"),
    ("blur=1,all=2", "all=LEVEL comes first"),
])
def test_a_bad_spec_is_one_line_naming_the_axis(text, message):
    with pytest.raises(UserError, match=message) as error:
        parse_spec("tea", text)
    assert "\n" not in str(error.value)


@pytest.mark.parametrize("content, message", [
    ({"blur": {"sigma_share": [0.01, "x"]}}, r"blur.sigma_share: must be \[LOW, HIGH\], two finite numbers"),
    ({"blur": {"sigma_share": [0.02, 0.01]}}, "blur.sigma_share: LOW 0.02 is above HIGH 0.01"),
    ({"blur": {"radius": [0, 1]}}, "blur.radius: unknown parameter; blur has sigma_share"),
    ({"fog": {"density": [0, 1]}}, "unknown axis 'fog' for tea"),
    ({"blur": [0, 1]}, "blur must be an object of PARAMETER"),
    ({"image_noise": {"sigma": [0, 500]}}, r"image_noise.sigma: \[0, 500\] is far outside level 3's"),
])
def test_a_bad_perturb_file_is_one_line_naming_the_field(tmp_path, content, message):
    path = tmp_path / "ranges.json"
    path.write_text(json.dumps(content))
    with pytest.raises(UserError, match=message) as error:
        parse_spec("tea", None, path)
    assert "\n" not in str(error.value)


def test_a_perturb_file_turns_its_axes_on_with_its_ranges(tmp_path):
    path = tmp_path / "ranges.json"
    path.write_text(json.dumps({"image_noise": {"sigma": [20, 20]}}))
    spec = parse_spec("tea", "blur=1", path)
    drawn = sample("tea", spec, np.random.SeedSequence(4))
    assert [axis.name for axis in drawn.axes] == ["image_noise", "blur"]
    assert drawn.values["image_noise"]["sigma"] == 20.0 and drawn.to_json()["levels"]["image_noise"] == "custom"


def test_each_axis_draws_from_its_own_stream():
    """Turning one axis on or off never changes what another draws."""
    alone = sample("tea", parse_spec("tea", "camera=2"), np.random.SeedSequence(8))
    together = sample("tea", parse_spec("tea", "all=2"), np.random.SeedSequence(8))
    assert alone.values["camera"] == together.values["camera"]
    assert sample("tea", parse_spec("tea", "camera=2"), np.random.SeedSequence(9)).values["camera"] != alone.values["camera"]
    for level in (1, 2, 3):
        drawn = sample("tea", parse_spec("tea", f"camera={level}"), np.random.SeedSequence(8)).values["camera"]
        bound = {1: 0.087, 2: 0.15, 3: 0.25}[level]
        assert abs(drawn["pitch_rad"]) <= bound and abs(drawn["yaw_rad"]) <= bound


# -- what each axis changes -------------------------------------------------------------------

def _still(tmp_path, task, text, seed=3):
    path = render_still(task, tmp_path / f"{task}-{text.replace(',', '_')}.png", width=64, height=48, seed=seed,
                        preset="fast", perturb=parse_spec(task, text))
    import cv2

    return cv2.imread(str(path))[..., ::-1].astype(np.float32)


# Visual axes a still shows (the occluder and the bystander pass by during an episode).
STILL_AXES = {"tea": ("lighting", "camera", "surfaces", "image_noise", "blur", "compression", "object_colour",
                      "distractors"),
              "greeting": ("lighting", "camera", "surfaces", "image_noise", "blur", "compression", "clothing", "props")}


@pytest.mark.parametrize("task", TASKS)
def test_each_visual_axis_at_level_3_changes_the_image_and_level_0_does_not(tmp_path, task):
    nominal = _still(tmp_path, task, "")
    assert np.array_equal(_still(tmp_path, task, "all=0"), nominal)
    for axis in STILL_AXES[task]:
        changed = np.abs(_still(tmp_path, task, f"{axis}=3") - nominal).mean()
        assert changed > 1.0, f"{axis} at level 3 changes the image by {changed:.2f} levels on average"


def test_blur_smooths_and_noise_roughens_the_image(tmp_path):
    """Image statistics: the high frequencies (differences of neighbouring pixels) fall with blur and rise with noise."""
    def roughness(image):
        return float(np.abs(np.diff(image, axis=1)).mean())

    nominal = roughness(_still(tmp_path, "tea", ""))
    assert roughness(_still(tmp_path, "tea", "blur=3")) < 0.8 * nominal
    assert roughness(_still(tmp_path, "tea", "image_noise=3")) > 1.5 * nominal


def test_the_occluder_crosses_between_the_camera_and_the_table_during_its_passes():
    from sim.tasks.tea.perturbations import occluder_position

    values = sample("tea", parse_spec("tea", "occluder=3"), np.random.SeedSequence(1)).values["occluder"]
    inside = [occluder_position(values, values["first_s"] + share * values["duration_s"]) for share in (0.1, 0.5, 0.9)]
    assert all(0.6 < x < 1.2 and 0.8 < z < 1.3 for x, _, z in inside), "between the demo camera (x 1.2) and the table"
    assert inside[0][1] < inside[1][1] < inside[2][1], "it sweeps across"
    assert occluder_position(values, values["first_s"] - 0.5)[2] < 0, "out of view between passes"


def test_object_size_scales_the_tea_things_in_the_compiled_model_and_keeps_their_mass():
    from sim.tasks.tea.perturbations import object_scale
    from sim.tasks.tea.scene import TEA_OBJECTS, build_tea_spec

    perturbation = sample("tea", parse_spec("tea", "object_size=3"), np.random.SeedSequence(3))
    scale = perturbation.values["object_size"]["scale"]
    models = []
    for drawn in (Perturbation(), perturbation):
        spec = build_tea_spec(np.random.default_rng(3))
        drawn.edit_spec(spec)
        models.append(spec.compile())
    plain, scaled = models
    assert 0.88 <= scale <= 1.12 and abs(scale - 1) > 0.01
    for name in TEA_OBJECTS:
        body = plain.body(name).id
        geoms = np.flatnonzero(plain.geom_bodyid == body)
        factor = object_scale(name, scale)  # the teabag's is never above 1
        assert np.allclose(scaled.geom_size[geoms], plain.geom_size[geoms] * factor)
        assert np.allclose(scaled.geom_pos[geoms], plain.geom_pos[geoms] * factor)
        assert scaled.body_mass[body] == pytest.approx(plain.body_mass[body]), f"{name} keeps its mass"


def test_fidgeting_moves_a_hand_during_its_bouts_only_and_is_recorded_as_no_response():
    from sim.tasks.greeting.dataset import GreetingStudy
    from sim.tasks.greeting.scene import PARTICIPANT_LEFT_HAND_BODY, PARTICIPANT_RIGHT_HAND_BODY
    from sim.tasks.greeting.session import GreetingConfig, GreetingWorld

    study = GreetingStudy.design(1, 1, 0, 1)
    perturbation = sample("greeting", parse_spec("greeting", "fidgeting=3"), np.random.SeedSequence(8))  # a bout at 1 s
    worlds = [GreetingWorld(study.participants[0], study.plans[0], np.random.default_rng(1),
                            GreetingConfig(render=False), np.random.default_rng(2), p)
              for p in (Perturbation(), perturbation)]
    bout = worlds[1].behaviour.fidget_bouts[0]
    hand = {"left": PARTICIPANT_LEFT_HAND_BODY, "right": PARTICIPANT_RIGHT_HAND_BODY}[bout.arm]
    apart = []  # (time, how far the fidgeting hand is from the same hand without the axis)
    while worlds[0].t < bout.start_s + bout.duration_s + 0.8:
        for world in worlds:
            world.advance(0.1)
        apart.append((worlds[0].t, np.linalg.norm(worlds[1].data.body(hand).xpos - worlds[0].data.body(hand).xpos)))
    during = max(d for t, d in apart if bout.start_s <= t < bout.start_s + bout.duration_s)
    before = max(d for t, d in apart if t < bout.start_s)
    after = apart[-1][1]
    assert during > 0.015 and before < 1e-6 and after < 0.005, (during, before, after)
    events = worlds[1].behaviour.events(worlds[1].t)
    assert ("fidgeting", bout.start_s, bout.start_s + bout.duration_s) in events
    assert [e for e in events if e[0] != "fidgeting"] == worlds[0].behaviour.events(worlds[0].t), "nothing else changes"


def _session(text, seed=2, render=False):
    from sim.tasks.greeting.dataset import GreetingStudy
    from sim.tasks.greeting.session import GreetingConfig, run_demonstration

    study = GreetingStudy.design(4, 1, 0, 1)
    plan = next(p for p in study.plans if p.compliant and "speech" in p.modalities)
    perturbation = sample("greeting", parse_spec("greeting", text), np.random.SeedSequence(seed)) if text else Perturbation()
    record = run_demonstration(study.participants[0], plan, np.random.default_rng(1),
                               GreetingConfig(render=render, width=32, height=24), np.random.default_rng(2),
                               perturbation=perturbation)
    return record, perturbation, study.participants[0]


def test_audio_noise_at_level_3_is_heard_at_its_signal_to_noise_ratio():
    from sim.tasks.greeting.audio import SAMPLE_RATE

    clean, _, person = _session("")
    noisy, perturbation, _ = _session("audio_noise=3")
    added = noisy.audio.samples - clean.audio.samples  # the same session, the same sounds
    response = next(s for s in clean.segments if s.label == "response")
    speech = clean.audio.samples[int(response.start_s * SAMPLE_RATE):int(response.end_s * SAMPLE_RATE)]
    measured = 20 * np.log10(np.sqrt(np.mean(speech ** 2)) / np.sqrt(np.mean(added ** 2)))
    asked = perturbation.values["audio_noise"]["snr_db"]
    assert 5.0 <= asked <= 10.0 and abs(measured - asked) < 2.0, (measured, asked)


def test_reverberation_keeps_sound_after_an_utterance_ends():
    """The room's response at level 3's reverberation time: the 0.3 s after an utterance hold its
    decaying echo, well above the room's own noise."""
    from sim.tasks.greeting.audio import ROBOT_VOICE, SAMPLE_RATE, RoomAcoustics, SoundTrack, synthesize

    rt60 = sample("greeting", parse_spec("greeting", "reverberation=3"), np.random.SeedSequence(2)).values[
        "reverberation"]["rt60_s"]
    utterance = synthesize("hello there how are you", ROBOT_VOICE, np.random.default_rng(0))
    tails = []
    for acoustics in (None, RoomAcoustics(speech_rms=0.175, rt60_s=rt60, seed=1)):
        track = SoundTrack(4.0, 0.002, np.random.default_rng(3), acoustics)
        track.add(utterance, 0.5)
        after = 0.5 + len(utterance) / SAMPLE_RATE
        tails.append(float(np.sqrt(np.mean(track.chunk(after + 0.02, after + 0.3) ** 2))))
    assert 0.9 <= rt60 <= 1.5 and tails[1] > 4 * tails[0], tails


def test_latency_at_level_3_answers_later():
    clean, _, _ = _session("")
    late, perturbation, _ = _session("latency=3")
    start = lambda record: next(s.start_s for s in record.segments if s.label == "response")  # noqa: E731
    shift = perturbation.values["latency"]["shift_s"]
    assert shift >= 0.7 and start(late) - start(clean) == pytest.approx(shift, abs=0.1)
    assert late.actions[-1] == "reward", "the participant still answers, and is rewarded"


# -- datasets ---------------------------------------------------------------------------------

GREETING = ["--episodes", "2", "--participants", "1", "--seed", "3", "--width", "32", "--height", "24"]


def test_level_0_is_the_dataset_without_perturbation_byte_for_byte(tmp_path):
    one = [*GREETING[2:], "--episodes", "1"]
    assert main(["generate", "greeting", "--out", str(tmp_path / "plain"), *one]) == 0
    assert main(["generate", "greeting", "--out", str(tmp_path / "zero"), *one, "--perturb", "all=0"]) == 0
    assert _files(tmp_path / "plain") == _files(tmp_path / "zero")


def test_a_perturbed_dataset_records_its_values_is_the_same_for_any_workers_and_validates(tmp_path, capsys):
    for name, workers in (("one", "1"), ("two", "2")):
        assert main(["generate", "greeting", "--out", str(tmp_path / name), *GREETING, "--perturb", "all=2",
                     "--workers", workers]) == 0
    assert _files(tmp_path / "one") == _files(tmp_path / "two")
    header = json.loads((tmp_path / "one" / "dataset.json").read_text())
    assert header["perturb"]["levels"]["audio_noise"] == 2
    metas = [json.loads((tmp_path / "one" / "episodes" / f"{i:06d}" / "meta.json").read_text()) for i in range(2)]
    assert metas[0]["perturbation"]["values"]["camera"] != metas[1]["perturbation"]["values"]["camera"]
    capsys.readouterr()
    assert main(["validate", str(tmp_path / "one")]) == 0

    # A rerun with another spec is refused, and nothing changes.
    before = _files(tmp_path / "one")
    capsys.readouterr()
    assert main(["generate", "greeting", "--out", str(tmp_path / "one"), *GREETING, "--perturb", "all=1"]) == 2
    assert "dataset.json was made with other settings: perturb" in capsys.readouterr().err
    assert _files(tmp_path / "one") == before

    # A value outside its level's range, and a missing block, are found by validate.
    meta_path = tmp_path / "one" / "episodes" / "000000" / "meta.json"
    metas[0]["perturbation"]["values"]["image_noise"]["sigma"] = 50.0
    meta_path.write_text(json.dumps(metas[0]))
    del metas[1]["perturbation"]
    (tmp_path / "one" / "episodes" / "000001" / "meta.json").write_text(json.dumps(metas[1]))
    capsys.readouterr()
    assert main(["validate", str(tmp_path / "one")]) == 1
    out = capsys.readouterr().out
    assert "perturbation: image_noise.sigma 50.0 outside level 2's 4..8 8-bit levels" in out
    assert "000001/meta.json: no perturbation block, though dataset.json records --perturb" in out


def test_a_bad_spec_on_the_command_line_exits_2_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "data"
    assert main(["generate", "greeting", "--out", str(out), *GREETING, "--perturb", "all=9"]) == 2
    assert "tlfd: error: --perturb all: the level must be 0-3, got 9" in capsys.readouterr().err
    assert not out.exists() or not os.listdir(out)


def test_perturb_list_names_every_axis_with_its_level_3_range(capsys):
    assert main(["perturb", "list", "tea"]) == 0
    out = capsys.readouterr().out
    for axis in task_axes("tea"):
        assert f"tea {axis.name} [" in out
    assert "    quality: 0: 100; 1: 70..90 JPEG quality; 2: 35..60 JPEG quality; 3: 10..25 JPEG quality" in out


def test_the_idle_axis_looks_away_more_and_murmurs_outside_the_response():
    from sim.tasks.greeting.audio import SAMPLE_RATE

    clean, _, _ = _session("")
    idle, perturbation, _ = _session("idle_behaviour=3")
    values = perturbation.values["idle_behaviour"]
    assert values["look_share"] <= 0.6 and values["murmurs"] >= 3
    # The oracle's truth is unchanged in kind: the same response, and the session still rewarded.
    assert [s.label for s in idle.segments] == [s.label for s in clean.segments] and idle.actions[-1] == "reward"
    # Sound that is no response: more energy outside every segment than the room had.
    outside = np.ones(len(clean.audio.samples), bool)
    for s in clean.segments + idle.segments:
        outside[int(s.start_s * SAMPLE_RATE):int(s.end_s * SAMPLE_RATE) + SAMPLE_RATE // 2] = False
    energy = lambda record: float(np.mean(record.audio.samples[outside[: len(record.audio.samples)]] ** 2))  # noqa: E731
    assert energy(idle) > 1.5 * energy(clean)


def test_the_seat_axis_moves_the_chair_and_the_participant_still_faces_the_robot():
    from sim.tasks.greeting.dataset import GreetingStudy
    from sim.tasks.greeting.session import GreetingConfig, GreetingWorld

    study = GreetingStudy.design(1, 1, 0, 1)
    perturbation = sample("greeting", parse_spec("greeting", "seat=3"), np.random.SeedSequence(3))
    worlds = [GreetingWorld(study.participants[0], study.plans[0], np.random.default_rng(1),
                            GreetingConfig(render=False), np.random.default_rng(2), p)
              for p in (Perturbation(), perturbation)]
    heads = [w.data.body("participant_head").xpos.copy() for w in worlds]
    shift = perturbation.values["seat"]
    moved = np.linalg.norm(heads[1][:2] - heads[0][:2])
    assert moved > 0.5 * max(abs(shift["distance_m"]), abs(shift["lateral_m"])) > 0.02
    assert all(w.head_box()[2] > w.head_box()[0] for w in worlds), "the head is in the head camera's view"
