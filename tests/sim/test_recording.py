"""The episode recorder: what is logged comes back from the .rrd, one chunk per entity (not per call),
in time order, and merge_parts puts every part's episodes into one file."""

import numpy as np
from rerun.chunk import RrdReader

from sim.recording import EpisodeRecorder, merge_parts


def chunks_by_entity(path):
    chunks = {}
    for chunk in RrdReader(path).store().stream():
        chunks.setdefault(chunk.entity_path, []).append(chunk)
    return chunks


def record_episode(path, index, frames=60):
    recorder = EpisodeRecorder(path, "temporal-lfd", "test", f"episodes/{index:06d}")
    rng = np.random.default_rng(index)
    for k in range(frames):
        t = k / 10
        recorder.image(t, "camera/demo", rng.integers(0, 255, (16, 16, 3), dtype=np.uint8))
        recorder.pose_matrix(t, "world/left_gripper/target", np.eye(4))
        recorder.pose(t, "world/cup", [0.0, 0.1, 0.8], [1.0, 0.0, 0.0, 0.0])
        recorder.scalar(t, "policy/wait_left_s", 6.0 - t)
        recorder.points(t, "world/points", rng.normal(size=(1 + k % 3, 3)), colors=[255, 0, 0])
    recorder.state(0.0, "subtask", "turn_on_oven")
    recorder.state(3.0, "subtask", "")
    recorder.state(1.0, "subtask", "pause")  # logged out of order: sent in time order
    recorder.text(2.0, "policy/decisions", "takes turn_on_oven")
    recorder.document(2.0, "policy/state", "**open**: add_water")
    return recorder.close()


def test_each_entity_is_one_chunk_with_every_row(tmp_path):
    path = record_episode(tmp_path / "part.rrd", 0)
    chunks = chunks_by_entity(path)
    data = {entity: c for entity, c in chunks.items() if entity.startswith("/episodes/")}
    assert sorted(data) == sorted(f"/episodes/000000/{name}" for name in (
        "camera/demo", "world/left_gripper/target", "world/cup", "policy/wait_left_s", "world/points", "subtask",
        "policy/decisions", "policy/state"))
    assert all(len(c) == 1 for c in data.values()), {e: len(c) for e, c in data.items()}
    rows = {entity.split("/", 3)[3]: c[0].num_rows for entity, c in data.items()}
    assert rows["camera/demo"] == rows["world/cup"] == rows["world/points"] == 60
    assert rows["subtask"] == 3 and rows["policy/decisions"] == 1
    lanes = data["/episodes/000000/subtask"][0].to_record_batch().to_pydict()
    times = next(v for k, v in lanes.items() if "sim_time" in k)
    assert times == sorted(times)
    states = next(v for k, v in lanes.items() if "state" in k.lower() and "time" not in k)
    assert [s[0] if isinstance(s, list) else s for s in states] == ["turn_on_oven", "pause", ""]


def test_merge_keeps_every_part(tmp_path):
    parts = [record_episode(tmp_path / f"{i:06d}.rrd", i, frames=10) for i in range(3)]
    merged = merge_parts(parts, tmp_path / "all.rrd", "temporal-lfd", "test")
    episodes = {entity.split("/")[2] for entity in chunks_by_entity(merged) if entity.startswith("/episodes/")}
    assert episodes == {"000000", "000001", "000002"}
