"""REPORT.md's stage lines put each stage's rate beside the limit the same run's speed section
measured (``execution.reproduce.limits``), and name the slowest stages with what their time is."""

import json

from execution.reproduce.limits import limit_text, slowest_lines, stage_limit
from execution.reproduce.stages import StageRecord


def _record(name, command, wall, cpu, results, folder):
    return StageRecord(name=name, section="tea", key="k", folder=folder, results=results, wall_s=wall,
                       command=command, config={}, seed=0, cpu_s=cpu)


def _records(tmp_path, speed=True):
    rollout = tmp_path / "tea_rollout"
    rollout.mkdir()
    (rollout / "eval_info.json").write_text(json.dumps({"per_episode": [{"duration_s": 100.0}, {"duration_s": 60.0}]}))
    records = {
        "tea_data": _record("tea_data", "tlfd generate tea --episodes 4 --width 112 --height 112 --out d", 300.0,
                            500.0, {"frames": 10000}, tmp_path),
        "tea_rollout": _record("tea_rollout", "tlfd rollout tea --model m --episodes 2 --out r", 30.0, 40.0, {}, rollout),
        "tea_model": _record("tea_model", "tlfd train tea --features --data d --out m", 200.0, 300.0, {}, tmp_path),
        "tea_experiments": _record("tea_experiments", "tlfd evaluate tea --experiments", 10.0, 12.0, {}, tmp_path),
    }
    if speed:
        records["speed_generation"] = _record("speed_generation", "python benchmarks/generate_rate.py tea", 5.0, 5.0,
                                              {"tea": {"width": 112, "height": 112, "raw_frames_per_cpu_s": 50.0}},
                                              tmp_path)
        records["speed_loop"] = _record("speed_loop", "python benchmarks/loop_rate.py tea", 5.0, 5.0,
                                        {"tea": {"render": False, "raw_cpu_realtime_factor": 20.0}}, tmp_path)
    return records


def test_generation_and_rollouts_are_beside_the_raw_rates_per_cpu_second(tmp_path):
    records = _records(tmp_path)
    generation = stage_limit(records["tea_data"], records)
    assert generation["kind"] == "generation" and generation["rate"] == 20.0 and generation["ratio"] == 0.4
    rollout = stage_limit(records["tea_rollout"], records)
    assert rollout["rate"] == 4.0 and rollout["ratio"] == 0.2 and "physics alone" in rollout["note"]
    assert "0.40 of its limit (50.0" in limit_text(generation)
    training = stage_limit(records["tea_model"], records)
    assert training["ratio"] is None and "does not record its samples" in limit_text(training)
    assert limit_text(stage_limit(records["tea_experiments"], records)) == ""


def test_without_the_speed_section_or_at_another_size_there_is_no_ratio_and_the_line_says_why(tmp_path):
    records = _records(tmp_path, speed=False)
    assert "speed section did not run" in limit_text(stage_limit(records["tea_data"], records))
    (tmp_path / "other").mkdir()
    records = _records(tmp_path / "other")
    records["tea_data"].results["frames"] = 10
    records["speed_generation"].results["tea"]["width"] = 64
    limit = stage_limit(records["tea_data"], records)
    assert limit["ratio"] is None and "measured 64x112" in limit["note"]


def test_the_slowest_stages_come_first_with_their_share_and_how_much_of_their_cpu_the_limit_would_take(tmp_path):
    lines = slowest_lines(_records(tmp_path), count=3)
    assert [line.split("`")[1] for line in lines] == ["tea_data", "tea_model", "tea_rollout"]
    assert "would take 200 of its 500 CPU s (40%)" in lines[0]
    assert "does not record its samples" in lines[1]


# A backbone small enough to time in a test: 16x16 frames, two conv layers.
TINY = {"image_size": 16, "channels": [4, 8], "bottleneck": 4, "batch_size": 4, "threads": 1, "epochs": 2,
        "frames_per_clip": 3}


def _tea_training(tmp_path, key="k"):
    """A ``tlfd train tea --features`` stage whose model records its backbone's clips, epochs and loop time."""
    from learning.perception.configuration_itr import ItrConfig

    out = tmp_path / "out"
    features = out / "stages" / "tea_model" / "model" / "features"
    features.mkdir(parents=True)
    ItrConfig(**TINY).save(features / "config.json")
    (features / "features.json").write_text(json.dumps({
        "labels": ["a", "b", "c"],
        "metrics": {"clips": {"train": 10}, "losses": {"backbone": [1.0, 0.5]}, "timings_s": {"backbone_s": 6.0}}}))
    record = StageRecord(name="tea_model", section="tea", key=key, folder=out / "stages" / "tea_model", results={},
                         wall_s=20.0, command="tlfd train tea --features --data stages/d --out stages/tea_model/model",
                         config={}, seed=0, cpu_s=30.0)
    return out, record


def test_a_tea_training_stage_is_beside_its_backbones_own_forward_backward_rate(tmp_path):
    out, record = _tea_training(tmp_path)
    # The network's rate as the report measured it earlier, kept beside the stage's key.
    (out / "training_limits.json").write_text(json.dumps({"tea_model": {
        "key": "k", "samples_per_s": 40.0, "flops_per_sample": 2e6, "threads": 1, "cpu_per_wall": 0.99}}))
    limit = stage_limit(record, {"tea_model": record})
    # 10 clips x 3 frames x 2 epochs in 6 s of the loop: 10 frames per s, a quarter of 40.
    assert limit["kind"] == "training" and limit["rate"] == 10.0 and limit["ratio"] == 0.25
    assert "60 frames over 2 epochs in 6 s" in limit_text(limit) and "0.1 GFLOP/s" in limit_text(limit)
    (line,) = slowest_lines({"tea_model": record}, {"tea_model": limit}, count=1)
    assert "training loop took 6 s of it" in line and "would take 2 s (25%)" in line


def test_a_stage_run_again_is_measured_again_and_a_busy_measurement_is_no_limit(tmp_path):
    out, record = _tea_training(tmp_path, key="new")
    (out / "training_limits.json").write_text(json.dumps({"tea_model": {
        "key": "old", "samples_per_s": 1e9, "flops_per_sample": 1.0, "threads": 1, "cpu_per_wall": 1.0}}))
    limit = stage_limit(record, {"tea_model": record})
    assert limit["limit"] != 1e9  # the old key's figure is not read (the new one: measured, or busy)
    (out / "training_limits.json").write_text(json.dumps({"tea_model": {
        "key": "new", "samples_per_s": 40.0, "flops_per_sample": 2e6, "threads": 2, "cpu_per_wall": 0.5}}))
    limit = stage_limit(record, {"tea_model": record})
    assert limit["ratio"] is None and "busy machine" in limit["note"]


def test_the_backbone_measurement_counts_forward_and_backward_per_frame():
    from execution.reproduce.training_limit import measure_backbone
    from learning.perception.configuration_itr import ItrConfig

    measured = measure_backbone(ItrConfig(**TINY).to_dict(), classes=3)
    # The forward's multiply-adds, by hand: conv 6->4 (stride 2, 8x8 out), pool to 4x4, conv 4->8,
    # the 1x1 bottleneck 8->4 and the 4->3 head; the backward costs one to two forwards more.
    forward = 2 * (8 * 8 * 4 * 6 * 9 + 4 * 4 * 8 * 4 * 9 + 4 * 4 * 4 * 8 + 4 * 3)
    assert 2 * forward <= measured["flops_per_sample"] <= 3 * forward
    assert measured["samples_per_s"] > 0 and measured["steps"] >= 3 and measured["batch"] == 4


def test_a_slowest_stage_line_says_what_an_evaluation_does_and_a_rate_above_its_limit_is_no_bound(tmp_path):
    records = _records(tmp_path)
    records["drqn_loo"] = _record("drqn_loo", "tlfd evaluate greeting --loo --model m --data d", 900.0, 1700.0, {},
                                  tmp_path)
    records["tea_data"].results["frames"] = 30000  # 60 frames per CPU s against a raw 50
    lines = {line.split("`")[1]: line for line in slowest_lines(records, count=3)}
    assert "a DRQN trained for each left-out participant" in lines["drqn_loo"]
    assert "1.20 of its raw limit" in lines["tea_data"] and "approximate" in lines["tea_data"]
    assert "would take" not in lines["tea_data"]
