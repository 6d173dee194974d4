"""The experiment sweeps on an executor: the DRQN's leave-one-participant-out folds and the MSS
experiments' cells give the same figures on Ray as one after another here, and the executor's
options are refused where there is no sweep to run."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("ray")  # the optional extra: pip install 'temporal-lfd[ray]'

from execution.cli import main
from learning.perception.configuration_itr import ItrConfig
from learning.policies.drqn.configuration_drqn import DrqnConfig
from learning.policies.drqn.modeling_drqn import DrqnModel, build_network
from sim.tasks.greeting.dataset import generate_greeting

SMALL_DRQN = DrqnConfig(image_size=36, conv1_filters=4, conv2_filters=8, conv3_filters=8, lstm_units=8, epochs=1,
                        threads=1)
TINY_FEATURES = ItrConfig(image_size=32, clip_frames=16, channels=[8, 16], bottleneck=8, epochs=2, frames_per_clip=4,
                          crop_pixels=2, gcn_hidden=16, gcn_epochs=4, spatial_epochs=4, threads=1)


@pytest.fixture(scope="module")
def drqn(tmp_path_factory):
    """Four sessions of two participants with depth, and a DRQN model folder of a small network."""
    import torch

    root = tmp_path_factory.mktemp("loo")
    data = root / "data"
    generate_greeting(data, 4, participants=2, seed=4, width=32, height=24, max_prompts=1, depth=True, progress=False)
    torch.manual_seed(0)
    DrqnModel("greeting", build_network(SMALL_DRQN), SMALL_DRQN, (32, 24), 1, 2.0, 1.0,
              {"test_groups": []}).save(root / "model")
    return root / "model", data


def _folds(out) -> dict[str, dict]:
    """Each fold's record without its wall time."""
    folds = {}
    for path in sorted((out / "folds").glob("*.json")):
        record = json.loads(path.read_text())
        record.pop("seconds")
        folds[path.stem] = record
    return folds


# slow (about 25 s): in CI, tests/execution/test_ray_executor.py checks that the same executor gives the
# same datasets and rollouts on Ray as in local processes; the folds' local path runs in test_drqn.
@pytest.mark.slow
def test_the_loo_folds_are_the_same_on_ray_as_one_after_another(ray_session, drqn, tmp_path):
    model, data = drqn
    base = ["evaluate", "greeting", "--loo", "--model", str(model), "--data", str(data)]
    assert main(base + ["--out", str(tmp_path / "here")]) == 0
    assert main(base + ["--out", str(tmp_path / "ray"), "--executor", "ray"]) == 0
    here, on_ray = _folds(tmp_path / "here"), _folds(tmp_path / "ray")
    assert len(here) == 2 and here == on_ray
    assert all(f["decision_points"] > 0 and len(f["chosen"]) == f["decision_points"] for f in here.values())
    metrics = json.loads((tmp_path / "ray" / "metrics.json").read_text())
    assert metrics["mean_accuracy"] == json.loads((tmp_path / "here" / "metrics.json").read_text())["mean_accuracy"]


@pytest.mark.slow  # trains a features model: 1.5 min on 2 cores; the cells' local path runs in test_reproduce
def test_the_mss_experiment_cells_are_the_same_on_ray_as_one_after_another(ray_session, tiny_tea, tmp_path):
    config = tmp_path / "itr.json"
    TINY_FEATURES.save(config)
    assert main(["train", "tea", "--features", "--features-config", str(config), "--data", str(tiny_tea),
                 "--out", str(tmp_path / "m")]) == 0
    base = ["evaluate", "tea", "--experiments", "--model", str(tmp_path / "m"), "--data", str(tiny_tea)]
    assert main(base + ["--out", str(tmp_path / "here")]) == 0
    assert main(base + ["--out", str(tmp_path / "ray"), "--executor", "ray"]) == 0
    here = json.loads((tmp_path / "here" / "experiments.json").read_text())
    on_ray = json.loads((tmp_path / "ray" / "experiments.json").read_text())
    assert here == on_ray
    assert set(here["fig4a"]) == {"temporal", "spatial"} and set(here["fig5"]) == {"maxent", "bc"}
    assert all(0 <= v <= 1 for figure in ("fig4a", "fig4b", "fig5") for row in here[figure].values()
               for v in row.values())


def test_executor_options_without_a_sweep_are_a_one_line_error(tmp_path, capsys):
    """Refused before any file is read: the folders need not exist."""
    model, data = tmp_path / "model", tmp_path / "data"
    code = main(["evaluate", "greeting", "--model", str(model), "--data", str(data), "--workers", "2"])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and "--loo" in err.strip().splitlines()[-1]
