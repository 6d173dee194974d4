"""The Ray executor: the same bytes as the local pool for datasets and rollouts, results handed back
as they finish, a job's own error, and a killed driver that leaves whole episodes only."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from greeting_segments import write_greeting_dataset
from processes import live_processes

pytest.importorskip("ray")  # the optional extra: pip install 'temporal-lfd[ray]'

from execution.cli import main
from execution.rollout import rollout
from formats.dataset import episode_dir
from formats.errors import UserError
from parallel.executors import LocalExecutor, RayExecutor
from formats.jsonfile import read_json_object
from learning.train import train_model
from sim.tasks.greeting.dataset import generate_greeting
from sim.video import read_video

GREETING = dict(episodes=3, participants=2, seed=5, width=32, height=24)
ROLLOUTS, ROLLOUT_SEED = 4, 3
RAY_AGENTS = ("ray::DashboardAgent", "ray::RuntimeEnvAgent")  # Ray's helpers, not workers: they write nothing


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The greeting dataset made by the local pool."""
    out = tmp_path_factory.mktemp("local") / "greeting"
    generate_greeting(out, progress=False, executor=LocalExecutor(1), **GREETING)
    return out


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    data = write_greeting_dataset(tmp_path_factory.mktemp("greeting") / "data", seed=0)
    return train_model("greeting", data, tmp_path_factory.mktemp("models") / "greeting")


def _generate_argv(out: Path) -> list[str]:
    return ["generate", "greeting", "--out", str(out), "--executor", "ray",
            *[f"--{k}={v}" for k, v in GREETING.items()]]


def assert_same_episodes(folder: Path, reference: Path, names: list[str]) -> None:
    for name in names:
        mine, theirs = folder / "episodes" / name, reference / "episodes" / name
        for file in ("segments.json", "meta.json", "audio.wav"):
            assert (mine / file).read_bytes() == (theirs / file).read_bytes(), f"{name}/{file}"
        assert np.array_equal(read_video(mine / "video.mp4"), read_video(theirs / "video.mp4")), name


def test_jobs_report_as_they_finish_and_a_jobs_error_is_its_own(ray_session, tmp_path):
    results = {}
    RayExecutor().run_each(pow, {key: (2, key) for key in (3, 1, 2)}, results.__setitem__)
    assert results == {1: 2, 2: 4, 3: 8}
    missing = tmp_path / "missing.json"
    with pytest.raises(UserError, match=f"{missing}"):
        RayExecutor().run_each(read_json_object, {0: (missing,)}, results.__setitem__)


def test_the_workers_get_the_rendering_variables(ray_session, monkeypatch):
    monkeypatch.setenv("MUJOCO_EGL_DEVICE_ID", "0")
    env = RayExecutor().worker_environment()
    assert env["MUJOCO_GL"] == os.environ["MUJOCO_GL"] and env["MUJOCO_EGL_DEVICE_ID"] == "0"
    seen = {}
    names = ("MUJOCO_GL", "MUJOCO_EGL_DEVICE_ID")
    RayExecutor().run_each(os.getenv, {name: (name,) for name in names}, seen.__setitem__)
    assert seen == {"MUJOCO_GL": os.environ["MUJOCO_GL"], "MUJOCO_EGL_DEVICE_ID": "0"}


def test_a_greeting_dataset_is_the_same_with_either_executor(ray_session, reference, tmp_path):
    """Made by a second driver that joins the running Ray as it would join a cluster (--address)."""
    address = ray_session.get_runtime_context().gcs_address
    argv = [sys.executable, "-m", "execution.cli", *_generate_argv(tmp_path / "ray"), "--address", address]
    run = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert (tmp_path / "ray" / "dataset.json").read_bytes() == (reference / "dataset.json").read_bytes()
    assert_same_episodes(tmp_path / "ray", reference, sorted(os.listdir(reference / "episodes")))


def test_rollouts_are_the_same_with_either_executor(ray_session, model_dir, tmp_path):
    rollout("greeting", model_dir, ROLLOUTS, tmp_path / "local", seed=ROLLOUT_SEED, render=False, progress=False)
    assert main(["rollout", "greeting", "--model", str(model_dir), "--out", str(tmp_path / "ray"), "--no-render",
                 "--episodes", str(ROLLOUTS), "--seed", str(ROLLOUT_SEED), "--executor", "ray"]) == 0
    assert (tmp_path / "ray" / "eval_info.json").read_bytes() == (tmp_path / "local" / "eval_info.json").read_bytes()
    assert json.loads((tmp_path / "ray" / "timing.json").read_text())["executor"] == "ray"


def _writers(session: int) -> list[int]:
    """The processes of ``session`` that may still write: every one but Ray's agents, which end
    on their own about a minute after their raylet."""
    return [pid for pid in live_processes(session)
            if not Path(f"/proc/{pid}/cmdline").read_bytes().startswith(tuple(a.encode() for a in RAY_AGENTS))]


# slow (about 30 s): the local pool's kill test runs in CI; this one is Ray's.
@pytest.mark.slow
def test_a_killed_ray_driver_leaves_whole_episodes_and_a_rerun_completes_them(ray_session, reference, tmp_path):
    out = tmp_path / "out"
    run = subprocess.Popen([sys.executable, "-m", "execution.cli", *_generate_argv(out), "--workers=2"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.time() + 120
        while not any((episode_dir(out, i) / "meta.json").exists() for i in range(GREETING["episodes"])):
            assert run.poll() is None and time.time() < deadline, "no episode finished"
            time.sleep(0.05)
    finally:
        os.kill(run.pid, signal.SIGKILL)
        run.wait()
    try:
        deadline = time.time() + 10
        while _writers(run.pid) and time.time() < deadline:
            time.sleep(0.1)
        assert _writers(run.pid) == [], "no Ray worker outlives the driver"
        finished = sorted(p.name for p in (out / "episodes").iterdir() if not p.name.startswith("."))
        assert 0 < len(finished) < GREETING["episodes"], "killed halfway"
        assert_same_episodes(out, reference, finished)  # whole, not half-written

        generate_greeting(out, progress=False, executor=RayExecutor(), **GREETING)
        assert not list((out / "episodes").glob(".*")), "no temporary folder is left"
        assert_same_episodes(out, reference, sorted(os.listdir(reference / "episodes")))
    finally:
        for pid in live_processes(run.pid):  # Ray's agents, rather than wait the minute they take
            os.kill(pid, signal.SIGKILL)
