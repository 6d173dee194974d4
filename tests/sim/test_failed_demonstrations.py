"""Failed demonstrations: what the writer writes of them is what the validator accepts, ``dataset.json``
counts them, ``successful`` asks for N successes, and learning leaves them out unread."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from formats.atomic import write_json_atomic
from formats.dataset import ATTEMPTS_PER_SUCCESSFUL, DatasetHeader, Segment, episode_dir, inspect_dataset
from learning.demonstrations import load_dataset
from sim.generation import episode_seeds, generate

FPS = 10


def _header(episodes=6, seed=7, successful=None):
    return DatasetHeader(task="toy", labels=("a", "b"), actors={"a": "robot", "b": "robot"}, fps=FPS, width=8,
                         height=8, cameras=("demo",), render_preset="fast", seed=seed, episodes=episodes,
                         successful=successful)


def toy_episode(index, seed_seq, folder, fail_share=0.5):
    """Two sub-tasks; a failed demonstration stops in ``a`` (its extent so far) or before ``b`` starts."""
    rng = np.random.default_rng(seed_seq)
    fails, before_start = rng.random() < fail_share, rng.random() < 0.5
    a_end = 1.5 if fails and not before_start else 2.0
    segments = [Segment.from_times("a", "robot", 0.5, a_end, FPS)]
    if not fails:
        segments.append(Segment.from_times("b", "robot", 2.5, 4.0, FPS))
    write_json_atomic(folder / "segments.json", [s.to_json() for s in segments])
    duration = segments[-1].end_s
    return {"seed": int(seed_seq.generate_state(1)[0]), "success": not fails, "duration_s": duration,
            "frames": int(np.floor(duration * FPS + 1e-9)) + 1}


def always_fails(index, seed_seq, folder):
    return toy_episode(index, seed_seq, folder, fail_share=1.0)


def _episodes(root, count):
    return [((episode_dir(root, i) / "segments.json").read_text(), (episode_dir(root, i) / "meta.json").read_text())
            for i in range(count)]


def _validate(root):
    dataset, problems = inspect_dataset(root, media="none")
    assert problems == [], problems
    return dataset


def test_failed_demonstrations_are_written_validated_and_counted(tmp_path):
    metas = generate(_header(), tmp_path, toy_episode, progress=False)
    failed = [i for i, m in enumerate(metas) if not m["success"]]
    assert 0 < len(failed) < len(metas), "seed 7 gives both kinds"
    header = json.loads((tmp_path / "dataset.json").read_text())
    assert header["failed_episodes"] == failed and header["episodes"] == 6
    dataset = _validate(tmp_path)
    assert [e.index for e in dataset.episodes if not e.success] == failed

    learned = load_dataset(tmp_path, "toy")
    assert learned.left_out == tuple(failed) and all(e.success for e in learned.episodes)
    assert len(learned.episodes) + len(failed) == 6


def test_a_dataset_without_failures_keeps_the_header_it_always_had(tmp_path):
    generate(_header(episodes=3), tmp_path, lambda i, s, f: toy_episode(i, s, f, fail_share=0.0), progress=False)
    written = (tmp_path / "dataset.json").read_bytes()
    fresh = tmp_path / "fresh.json"
    write_json_atomic(fresh, _header(episodes=3).to_json())
    assert written == fresh.read_bytes(), "no key is added where nothing failed"
    assert b"failed_episodes" not in written and b"successful" not in written


def test_successful_n_makes_the_first_episodes_of_the_seed_that_hold_n_successes(tmp_path):
    metas = generate(_header(episodes=4, successful=4), tmp_path / "asked", toy_episode, progress=False)
    made = len(metas)
    assert sum(m["success"] for m in metas) == 4 and metas[-1]["success"] and made > 4
    header = json.loads((tmp_path / "asked" / "dataset.json").read_text())
    assert header["episodes"] == made and header["successful"] == 4
    _validate(tmp_path / "asked")
    # The same episodes as a dataset of that fixed size: episode i's seed does not depend on the count.
    generate(_header(episodes=made), tmp_path / "fixed", toy_episode, progress=False)
    assert _episodes(tmp_path / "asked", made) == _episodes(tmp_path / "fixed", made)
    assert episode_seeds(7, made)[2].spawn_key == episode_seeds(7, 3)[2].spawn_key

    # A run killed in its first round resumes into the same dataset: the rounds go the same way.
    cut = tmp_path / "cut"
    shutil.copytree(tmp_path / "asked", cut)
    shutil.rmtree(episode_dir(cut, made - 1))
    write_json_atomic(cut / "dataset.json", _header(episodes=4, successful=4).to_json())
    _, problems = inspect_dataset(cut, media="none")
    assert any("field 'successful' asks for 4 successful demonstrations, but 3 of the 4 episodes" in p
               for p in problems), problems
    rerun = generate(_header(episodes=4, successful=4), cut, toy_episode, progress=False)
    assert len(rerun) == made and _episodes(cut, made) == _episodes(tmp_path / "asked", made)
    assert (cut / "dataset.json").read_bytes() == (tmp_path / "asked" / "dataset.json").read_bytes()


def test_successful_n_gives_up_after_its_limit_and_says_so(tmp_path):
    from execution.tasks.base import generate_summary

    metas = generate(_header(episodes=2, successful=2), tmp_path, always_fails, progress=False)
    assert len(metas) == ATTEMPTS_PER_SUCCESSFUL * 2
    _validate(tmp_path)
    line, status = generate_summary(tmp_path, metas)
    assert status == 1 and "20 demonstrations, 0 successful, 20 failed (episodes 0, 1" in line
    assert "fewer than the 2 successful asked" in line


def test_the_summary_counts_failures_and_exits_0_when_the_dataset_asked_for_is_written(tmp_path):
    from execution.tasks.base import generate_summary

    metas = generate(_header(), tmp_path, toy_episode, progress=False)
    failed = [i for i, m in enumerate(metas) if not m["success"]]
    line, status = generate_summary(tmp_path, metas)
    assert status == 0 and line.startswith(f"{tmp_path}: 6 demonstrations, {6 - len(failed)} successful, "
                                           f"{len(failed)} failed (episode")


def _edit(path: Path, change) -> None:
    path.write_text(json.dumps(change(json.loads(path.read_text()))))


def test_the_validator_holds_every_episode_to_the_same_rules(tmp_path):
    metas = generate(_header(), tmp_path, toy_episode, progress=False)
    failed = [i for i, m in enumerate(metas) if not m["success"]]
    ok = next(i for i, m in enumerate(metas) if m["success"])
    # The writer before this fix: a sub-task that failed before it started, as a zero-length segment.
    _edit(episode_dir(tmp_path, failed[0]) / "segments.json",
          lambda segs: segs + [{**Segment.from_times("b", "robot", 1.5, 1.5, FPS).to_json()}])
    _edit(episode_dir(tmp_path, ok) / "segments.json", lambda segs: [])
    _edit(tmp_path / "dataset.json", lambda h: {**h, "failed_episodes": failed[1:]})
    _, problems = inspect_dataset(tmp_path, media="none")
    assert any(f"{failed[0]:06d}/segments.json: segment 1: needs finite times with 0 <= start_s < end_s" in p
               for p in problems)
    assert any(f"{ok:06d}/segments.json: no segments (a successful episode" in p for p in problems)
    assert any(f"field 'failed_episodes' says {failed[1:]}, but the episodes' meta.json say {failed}" in p
               for p in problems)
    assert len(problems) == 3, problems

    # A failed episode may have no segment at all (it failed before its first sub-task started).
    _edit(episode_dir(tmp_path, ok) / "segments.json", lambda segs: [Segment.from_times("a", "robot", 0.5, 2.0, FPS).to_json()])
    _edit(episode_dir(tmp_path, failed[0]) / "segments.json", lambda segs: [])
    _edit(tmp_path / "dataset.json", lambda h: {**h, "failed_episodes": failed})
    _validate(tmp_path)


def zero_length(index, seed_seq, folder):
    meta = toy_episode(index, seed_seq, folder)
    if index == 1:
        write_json_atomic(folder / "segments.json", [Segment.from_times("a", "robot", 1.5, 1.5, FPS).to_json()])
    return meta


def test_the_writer_refuses_to_keep_an_episode_the_validator_would_refuse(tmp_path):
    with pytest.raises(RuntimeError, match="episode 1 as its task wrote it breaks the dataset format: .*segment 0: "
                                           "needs finite times with 0 <= start_s < end_s"):
        generate(_header(), tmp_path, zero_length, progress=False)
    assert not episode_dir(tmp_path, 1).exists()


def test_learning_leaves_failed_demonstrations_out_before_reading_their_segments(tmp_path):
    metas = generate(_header(), tmp_path, toy_episode, progress=False)
    failed = [i for i, m in enumerate(metas) if not m["success"]]
    (episode_dir(tmp_path, failed[0]) / "segments.json").write_text("[{\"label\": \"a\", \"start_s\": 2, \"end_s\": 2}]")
    assert inspect_dataset(tmp_path, media="none")[1], "validate still checks it"
    assert load_dataset(tmp_path, "toy").left_out == tuple(failed), "learning never reads it"


def test_a_header_asking_for_other_successes_is_refused_on_rerun(tmp_path):
    from formats.errors import UserError

    generate(_header(episodes=2, successful=2), tmp_path, toy_episode, progress=False)
    with pytest.raises(UserError, match="successful 2 \\(asked 3\\)"):
        generate(_header(episodes=3, successful=3), tmp_path, toy_episode, progress=False)


# -- tea ----------------------------------------------------------------------------------------

def test_a_sub_task_that_fails_before_it_starts_has_no_segment_one_that_stops_has_its_extent():
    from sim.tasks.tea.dataset import performed_segments
    from sim.tasks.tea.world import SkillResult

    results = [SkillResult("turn_on_oven", True, "", 1.3, 14.384, 0.004, 0.01),
               SkillResult("add_water", False, "grasp failed", 15.416, 17.2, 0.004, 0.01),
               SkillResult("add_milk", False, "precondition: the milk_jug leans 90 deg", 76.824, 76.824, 0.0, 0.0)]
    segments = performed_segments(results, FPS)
    assert [(s.label, s.start_s, s.end_s) for s in segments] == [("turn_on_oven", 1.3, 14.384),
                                                                    ("add_water", 15.416, 17.2)]


# slow (20-40 s: five sub-tasks of real tea physics): in CI, the tests above write failed
# episodes from injected failures, and tests/execution/test_failed_demonstrations_cli.py takes
# slipping grasps through generate, validate, train and evaluate.
@pytest.mark.slow
def test_the_reported_failure_writes_a_dataset_that_validates_and_is_left_out(tmp_path):
    """The issue's episode 4 (``--order varied --seed 555001``: add_sugar knocks the milk jug over
    and add_milk's precondition fails), made alone, small, into a dataset of its own."""
    from sim.tasks.tea.dataset import Demonstrator, TeaConfig, TeaEpisode
    from sim.tasks.tea.task import ACTORS, SUBTASKS

    seed = 555001
    people = Demonstrator.sample(4, np.random.default_rng(np.random.SeedSequence([seed, 0x7EA])))
    episode = TeaEpisode(tuple(people), TeaConfig(width=8, height=8, order="varied", subtasks=5), seed)
    fourth = episode_seeds(seed, 5)[4]
    header = DatasetHeader(task="tea", labels=SUBTASKS, actors=ACTORS, fps=10, width=8, height=8, cameras=("demo",),
                           render_preset="fast", seed=seed, episodes=1)
    [meta] = generate(header, tmp_path, lambda index, seed_seq, folder: episode(4, fourth, folder), progress=False)
    assert not meta["success"] and meta["failure"].startswith("add_milk: precondition: the milk_jug leans")
    segments = json.loads((episode_dir(tmp_path, 0) / "segments.json").read_text())
    assert [s["label"] for s in segments] == ["turn_on_oven", "add_water", "add_teabag", "add_sugar"]
    assert meta["performed"] == [s["label"] for s in segments]
    assert all(s["start_s"] < s["end_s"] for s in segments)
    assert json.loads((tmp_path / "dataset.json").read_text())["failed_episodes"] == [0]
    dataset, problems = inspect_dataset(tmp_path)
    assert problems == [] and not dataset.episodes[0].success
    assert load_dataset(tmp_path, "tea").left_out == (0,)
