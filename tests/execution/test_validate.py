"""Bad data cannot pass silently: a dataset the simulator generated and the model trained on it,
copied and broken one way at a time, are refused by every command that reads them (one line naming
the file and what was expected, exit 2, nothing written) and listed in full by ``tlfd validate``."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import pytest

from execution.cli import main
from learning.train import train_model
from sim.tasks.greeting.dataset import generate_greeting


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    root = tmp_path_factory.mktemp("validate")
    data = root / "data"
    generate_greeting(data, episodes=4, participants=2, seed=3, width=32, height=24, progress=False)
    return data, train_model("greeting", data, root / "model")


def tree_hash(root: Path) -> str:
    digest = hashlib.sha256()
    for path in sorted(p for p in root.rglob("*") if p.is_file()):
        digest.update(str(path.relative_to(root)).encode() + path.read_bytes())
    return digest.hexdigest()


def edit_json(path: Path, change) -> None:
    path.write_text(json.dumps(change(json.loads(path.read_text()))))


def first_robot(segments):
    return next(s for s in segments if s["label"] == "sd")


def overlap_same_label(d):
    edit_json(d / "episodes/000000/segments.json",
              lambda segs: sorted(segs + [{**first_robot(segs), "start_s": first_robot(segs)["start_s"] + 0.2,
                                           "start_frame": first_robot(segs)["start_frame"] + 3}],
                                  key=lambda s: s["start_s"]))


def past_the_end(d):
    def change(segs):
        last = segs[-1]
        return segs[:-1] + [{**last, "end_s": 500.0, "end_frame": 7500}]
    edit_json(d / "episodes/000001/segments.json", change)


def frames_disagree(d):
    edit_json(d / "episodes/000000/segments.json", lambda segs: [{**segs[0], "start_frame": segs[0]["start_frame"] + 4}] + segs[1:])


def repeated(d):
    def change(segs):
        sd = first_robot(segs)
        return [{**sd, "start_s": 0.0, "end_s": 0.05, "start_frame": 0, "end_frame": 1}] + segs
    edit_json(d / "episodes/000002/segments.json", change)


def truncated_video(d):
    video = d / "episodes/000003/video.mp4"
    video.write_bytes(video.read_bytes()[: video.stat().st_size // 2])


def short_audio(d):
    audio = d / "episodes/000003/audio.wav"
    audio.write_bytes(audio.read_bytes()[: 44 + 16000 * 2])



DATASET_CASES = [
    (overlap_same_label, "two 'sd' segments overlap"),
    (past_the_end, "after the episode's end"),
    (frames_disagree, "disagree with its times"),
    (lambda d: (d / "episodes/000002/segments.json").write_text("[]"), "no segments"),
    (repeated, "'sd' occurs more than once"),
    (truncated_video, "000003/video.mp4: "),
    (short_audio, "000003/audio.wav: lasts"),
    (lambda d: edit_json(d / "episodes/000001/meta.json", lambda m: {**m, "duration_s": "long"}),
     "field 'duration_s' must be a number"),
]


@pytest.mark.parametrize("breaking, message", DATASET_CASES, ids=[m for _, m in DATASET_CASES])
def test_a_broken_dataset_is_refused_by_train_and_listed_by_validate(generated, tmp_path, capsys, breaking, message):
    data = tmp_path / "data"
    shutil.copytree(generated[0], data)
    breaking(data)
    before = tree_hash(data)
    assert main(["train", "greeting", "--data", str(data), "--out", str(tmp_path / "model")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("tlfd: error: ") and err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "model").exists() and tree_hash(data) == before
    assert main(["validate", str(data)]) == 1
    out = capsys.readouterr().out
    assert message in out and out.strip().endswith("found")


def test_validate_lists_every_problem_not_only_the_first(generated, tmp_path, capsys):
    data = tmp_path / "data"
    shutil.copytree(generated[0], data)
    overlap_same_label(data)
    past_the_end(data)
    truncated_video(data)
    assert main(["validate", str(data)]) == 1
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[-1] == f"{len(lines) - 1} problems found" and len(lines) - 1 >= 3
    assert any("overlap" in line for line in lines) and any("episode's end" in line for line in lines)
    assert any("video.mp4" in line for line in lines)


def test_a_valid_dataset_and_model_give_one_line_and_exit_zero(generated, capsys):
    data, model = generated
    assert main(["validate", str(data)]) == 0
    assert capsys.readouterr().out.count("\n") == 1
    assert main(["validate", str(data), "--decode"]) == 0
    assert "a valid greeting dataset: 4 episodes" in capsys.readouterr().out
    assert main(["validate", str(model)]) == 0
    assert "a valid itbn model for task greeting" in capsys.readouterr().out


def negative_wait(m):
    edit_json(m / "model.json", lambda d: {**d, "waits_s": {**d["waits_s"], "sd": -2.0}})


def unknown_edge(m):
    edit_json(m / "model.json", lambda d: {**d, "itbn": {**d["itbn"], "edges": d["itbn"]["edges"] + [["sd", "dance"]]}})


def cycle(m):
    def change(d):
        edges = d["itbn"]["edges"]
        x, y = edges[0]
        return {**d, "itbn": {**d["itbn"], "edges": edges + [[y, x]]}}
    edit_json(m / "model.json", change)


def bad_probability(m):
    def change(d):
        cpds = [dict(c) for c in d["itbn"]["cpds"]]
        cpds[0]["values"] = [[1.5 for _ in row] for row in cpds[0]["values"]]
        return {**d, "itbn": {**d["itbn"], "cpds": cpds}}
    edit_json(m / "model.json", change)


def edit_cpds(m, change):
    """Change the saved ITBN's tables with ``change(cpds)`` (a list of dicts, changed in place)."""
    def edit(d):
        cpds = [dict(c) for c in d["itbn"]["cpds"]]
        change(cpds)
        return {**d, "itbn": {**d["itbn"], "cpds": cpds}}
    edit_json(m / "model.json", edit)


def with_parents(cpds, index, change):
    cpds[index]["parents"] = [dict(p) for p in cpds[index]["parents"]]
    change(cpds[index]["parents"])


def first_with_parents(cpds):
    return next(i for i, c in enumerate(cpds) if c["parents"])


# A model is loaded without pgmpy (the compiled inference needs none), so the checks its
# check_model made at load time are the loader's own: these would pass the probability checks.
def missing_parent_table(m):
    edit_cpds(m, lambda cpds: with_parents(cpds, first_with_parents(cpds),
                                           lambda parents: parents[0].update(name="nobody")))


def parent_states_disagree(m):
    edit_cpds(m, lambda cpds: with_parents(cpds, first_with_parents(cpds),
                                           lambda parents: parents[0].update(states=parents[0]["states"][::-1])))


def wrong_shape(m):
    def change(cpds):
        i = first_with_parents(cpds)
        cpds[i]["values"] = [row[:1] for row in cpds[i]["values"]]
        cpds[i]["values"] = [[v / sum(r[0] for r in cpds[i]["values"])] for [v] in cpds[i]["values"]]
    edit_cpds(m, change)


def event_without_table(m):
    edit_cpds(m, lambda cpds: cpds.pop(0))


MODEL_CASES = [
    (missing_parent_table, "has parent 'nobody', which has no table"),
    (parent_states_disagree, "gives parent"),
    (wrong_shape, "its states and parents make it"),
    (event_without_table, "has no table for the event"),
    (negative_wait, "field 'waits_s' of 'sd' must be a number >= 0"),
    (unknown_edge, "'dance' is not an event"),
    (cycle, "has a cycle"),
    (bad_probability, "probabilities summing to 1"),
    (lambda m: edit_json(m / "config.json", lambda c: {**c, "eps": "small"}), "field 'eps' must be a number"),
    (lambda m: edit_json(m / "config.json", lambda c: {**c, "window_frames": 20.5}),
     "field 'window_frames' must be an integer"),
]


@pytest.mark.parametrize("breaking, message", MODEL_CASES, ids=[m for _, m in MODEL_CASES])
def test_a_broken_model_is_refused_by_rollout_and_evaluate_and_listed_by_validate(generated, tmp_path, capsys,
                                                                                   breaking, message):
    data, original = generated
    model = tmp_path / "model"
    shutil.copytree(original, model)
    breaking(model)
    before = tree_hash(model)
    assert main(["rollout", "greeting", "--model", str(model), "--episodes", "1", "--out", str(tmp_path / "r"),
                 "--no-render"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("tlfd: error: ") and err.count("\n") == 1 and message in err and str(model) in err, err
    assert main(["evaluate", "greeting", "--model", str(model), "--data", str(data)]) == 2
    assert message in capsys.readouterr().err
    assert tree_hash(model) == before and not (tmp_path / "r" / "eval_info.json").exists()
    assert main(["validate", str(model)]) == 1
    assert message in capsys.readouterr().out


LABEL_CASES = [
    (lambda text: text + "prompt_s 1.0\nprompt_e 50.0\n", "after the episode's end"),
    (lambda text: text + "sd_s 0.2\nsd_e 0.5\n", "occurs more than once"),
    (lambda text: text.replace("sd_e ", "sd_e inf #", 1), "'inf' is not a time in seconds"),
    (lambda text: text.replace("sd_s ", "sd_s nan #", 1), "'nan' is not a time in seconds"),
]


@pytest.mark.parametrize("change, message", LABEL_CASES, ids=[m for _, m in LABEL_CASES])
def test_imported_labels_keep_the_datasets_rules(generated, tmp_path, capsys, change, message):
    data = tmp_path / "data"
    shutil.copytree(generated[0], data)
    assert main(["labels", "export", str(data)]) == 0
    capsys.readouterr()
    labels = data / "episodes" / "000000" / "labels.trlfd.txt"
    labels.write_text(change(labels.read_text()))
    before = tree_hash(data)
    assert main(["labels", "import", str(data)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "000000/labels.trlfd.txt" in err, err
    assert tree_hash(data) == before
