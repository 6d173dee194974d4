"""Interrupted and concurrent rollouts: the lock, and workers that die with their run."""

import os
import signal
import subprocess
import sys
import time

import pytest
from processes import live_processes, survivors
from greeting_segments import write_greeting_dataset

from execution.cli import main
from execution.rollout import rollout

from formats.errors import UserError
from parallel.locking import output_lock
from learning.train import train_model

EPISODES, SEED = 8, 6


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    data = write_greeting_dataset(tmp_path_factory.mktemp("greeting") / "data", seed=0)
    return train_model("greeting", data, tmp_path_factory.mktemp("models") / "greeting")


def _argv(model_dir, out, workers):
    return ["rollout", "greeting", "--model", str(model_dir), "--out", str(out), "--episodes", str(EPISODES),
            "--seed", str(SEED), "--workers", str(workers), "--no-render"]


def test_a_second_rollout_into_a_locked_folder_is_refused_in_one_line(model_dir, tmp_path, capsys):
    with output_lock(tmp_path):
        with pytest.raises(UserError, match=f"{tmp_path}: another run \\(process {os.getpid()}\\) is writing"):
            rollout("greeting", model_dir, 1, tmp_path, render=False, progress=False)
        assert main(_argv(model_dir, tmp_path, 1)) == 2
    assert capsys.readouterr().err.splitlines() == [
        f"tlfd: error: {tmp_path}: another run (process {os.getpid()}) is writing into this folder; "
        "wait for it to end or choose another folder"]
    assert not (tmp_path / "eval_info.json").exists()


# slow (about a minute): the generation kill test (tests/sim/test_interruption.py) checks the same
# pool shutdown, and the greeting rollout tests check that a rerun completes an interrupted run.
@pytest.mark.slow
def test_a_killed_two_worker_rollout_leaves_no_process_and_a_rerun_completes_it(model_dir, tmp_path):
    reference = tmp_path / "reference"
    rollout("greeting", model_dir, EPISODES, reference, seed=SEED, render=False, progress=False)
    out = tmp_path / "out"
    run = subprocess.Popen([sys.executable, "-m", "execution.cli", *_argv(model_dir, out, 2)],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.time() + 120
        while not list((out / ".episodes").glob("0*.json")):
            assert run.poll() is None and time.time() < deadline, "no episode finished"
            time.sleep(0.02)
        assert len(live_processes(run.pid)) >= 3, "the run, its two workers (and the resource tracker)"
    finally:
        os.kill(run.pid, signal.SIGKILL)
        run.wait()
    assert survivors(run.pid) == [], "no worker outlives its run"
    assert not (out / "eval_info.json").exists(), "killed halfway"

    rerun = subprocess.run([sys.executable, "-m", "execution.cli", *_argv(model_dir, out, 2)],
                           capture_output=True, text=True, timeout=120)
    assert rerun.returncode == 0, rerun.stderr
    assert (out / "eval_info.json").read_bytes() == (reference / "eval_info.json").read_bytes()
    assert sorted(p.name for p in out.iterdir()) == [".lock", "eval_info.json", "timing.json"]
