"""Interrupted and concurrent generation: the lock, workers that die with their run, twins, and the
rule that a rerun must ask for the same dataset."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from processes import live_processes, survivors


from formats.atomic import write_json_atomic
from formats.dataset import DatasetHeader, Segment, episode_dir
from formats.errors import UserError
from parallel.locking import output_lock
from sim.generation import generate
from sim.video import read_video


def _header(episodes=4, seed=3):
    return DatasetHeader(task="toy", labels=("a",), actors={"a": "robot"}, fps=10, width=8, height=8,
                         cameras=("demo",), render_preset="fast", seed=seed, episodes=episodes)


def toy_episode(index, seed_seq, folder):
    start = float(np.random.default_rng(seed_seq).uniform(0, 1))
    write_json_atomic(folder / "segments.json", [Segment.from_times("a", "robot", start, start + 1, 10).to_json()])
    return {"seed": int(seed_seq.generate_state(1)[0]), "success": True, "frames": 20}


def twin_on_one(index, seed_seq, folder):
    """Episode 1 is also finished in its final folder meanwhile, as a killed run's worker would."""
    if index == 1:
        twin = episode_dir(folder.parents[1], index)
        twin.mkdir()
        write_json_atomic(twin / "meta.json", toy_episode(index, seed_seq, twin))
    return toy_episode(index, seed_seq, folder)


def _files(root):
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_a_rerun_that_asks_for_another_count_is_refused_and_says_what_differs(tmp_path):
    generate(_header(episodes=4), tmp_path, toy_episode, progress=False)
    before = _files(tmp_path)
    for episodes in (6, 2):
        with pytest.raises(UserError, match=rf"dataset.json was made with other settings: episodes 4 \(asked {episodes}\)"):
            generate(_header(episodes=episodes), tmp_path, toy_episode, progress=False)
    assert _files(tmp_path) == before, "a refused rerun changes nothing"
    assert len(generate(_header(episodes=4), tmp_path, toy_episode, progress=False)) == 4


def test_the_greeting_study_is_planned_from_its_size():
    """Why a greeting dataset cannot be extended: its first episodes depend on the total count."""
    from sim.tasks.greeting.dataset import GreetingStudy

    small, large = GreetingStudy.design(6, 2, 0, 1), GreetingStudy.design(8, 2, 0, 1)
    assert small.plans != large.plans[:6]


def test_a_finished_twin_is_kept_without_error(tmp_path):
    metas = generate(_header(), tmp_path, twin_on_one, workers=1, progress=False)
    assert sorted(os.listdir(tmp_path / "episodes")) == ["000000", "000001", "000002", "000003"]
    fresh = tmp_path / "fresh"
    assert metas == generate(_header(), fresh, toy_episode, progress=False)
    assert _files(tmp_path / "episodes") == _files(fresh / "episodes")


def test_a_locked_folder_is_refused_and_a_dead_runs_temporaries_are_removed(tmp_path):
    leftovers = [tmp_path / ".dataset.json.tmp", tmp_path / "episodes" / ".000001.tmp" / "video.mp4",
                 tmp_path / ".rerun" / ".000001.rrd.tmp"]
    for path in leftovers:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(b"half")
    with output_lock(tmp_path):
        with pytest.raises(UserError, match=f"{tmp_path}: another run \\(process {os.getpid()}\\) is writing"):
            generate(_header(), tmp_path, toy_episode, progress=False)
        assert all(path.exists() for path in leftovers), "nothing is touched without the lock"
    generate(_header(), tmp_path, toy_episode, progress=False)
    assert not any(path.exists() for path in leftovers)
    assert not list((tmp_path / "episodes").glob(".*")) and not list(tmp_path.glob(".*.tmp"))


# The kill test: a two-worker greeting run, killed with SIGKILL, then completed by a rerun.
GREETING = dict(episodes=6, participants=2, seed=7, width=32, height=24)


def _argv(out, workers):
    return [sys.executable, "-m", "execution.cli", "generate", "greeting", "--out", str(out),
            "--workers", str(workers), *[f"--{k}={v}" for k, v in GREETING.items()]]


def _wait(condition, what, proc, timeout=120):
    deadline = time.time() + timeout
    while not condition():
        assert proc.poll() is None and time.time() < deadline, f"{what} never happened"
        time.sleep(0.05)


def test_a_killed_two_worker_run_leaves_no_process_and_a_rerun_completes_it(tmp_path):
    from sim.tasks.greeting.dataset import generate_greeting

    reference = tmp_path / "reference"
    generate_greeting(reference, workers=1, progress=False, **GREETING)
    out = tmp_path / "out"
    run = subprocess.Popen(_argv(out, 2), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                           start_new_session=True)
    try:
        # The lock holder writes its pid into the lock file (probing with flock could steal the lock).
        _wait(lambda: (out / ".lock").exists() and (out / ".lock").read_text() == f"{run.pid}\n", "taking the lock", run)
        # The run is stopped while the second asks, so that it cannot finish and free the folder
        # first: on a loaded machine the second process took longer to start than the run's six
        # episodes took to make. A stopped process keeps its lock.
        os.killpg(run.pid, signal.SIGSTOP)
        try:
            second = subprocess.run(_argv(out, 1), capture_output=True, text=True, timeout=120)
        finally:
            os.killpg(run.pid, signal.SIGCONT)
        assert second.returncode == 2 and second.stderr.splitlines() == [
            f"tlfd: error: {out}: another run (process {run.pid}) is writing into this folder; "
            "wait for it to end or choose another folder"]
        _wait(lambda: (episode_dir(out, 0) / "meta.json").exists() or (episode_dir(out, 1) / "meta.json").exists(),
              "a finished episode", run)
        assert len(live_processes(run.pid)) >= 3, "the run, its two workers (and the resource tracker)"
    finally:
        os.kill(run.pid, signal.SIGKILL)
        run.wait()
    assert survivors(run.pid) == [], "no worker outlives its run"
    finished = [p.name for p in (out / "episodes").iterdir() if not p.name.startswith(".")]
    assert 0 < len(finished) < GREETING["episodes"], "killed halfway"

    rerun = subprocess.run(_argv(out, 2), capture_output=True, text=True, timeout=120)
    assert rerun.returncode == 0, rerun.stderr
    assert not list((out / "episodes").glob(".*")), "no temporary folder is left"
    assert (out / "dataset.json").read_bytes() == (reference / "dataset.json").read_bytes()
    assert sorted(os.listdir(out / "episodes")) == sorted(os.listdir(reference / "episodes"))
    for episode in sorted((reference / "episodes").iterdir()):
        resumed = out / "episodes" / episode.name
        for name in ("segments.json", "meta.json", "audio.wav"):
            assert (resumed / name).read_bytes() == (episode / name).read_bytes(), f"{episode.name}/{name}"
        assert np.array_equal(read_video(resumed / "video.mp4"), read_video(episode / "video.mp4")), episode.name


def test_a_rerun_makes_again_an_episode_whose_video_was_cut_short(tmp_path, capsys):
    from sim.tasks.greeting.dataset import generate_greeting

    options = dict(episodes=2, participants=1, seed=2, width=32, height=24, progress=False)
    generate_greeting(tmp_path / "data", **options)
    video = tmp_path / "data" / "episodes" / "000001" / "video.mp4"
    whole = video.read_bytes()
    video.write_bytes(whole[: len(whole) // 3])
    generate_greeting(tmp_path / "data", **options)
    assert "000001: broken" in capsys.readouterr().err
    assert video.read_bytes() == whole
