"""The LeRobot v3.0 export and import, read back with pyarrow and PyAV (lerobot itself is too heavy
for CI: benchmarks/lerobot_check.sh loads an export with LeRobotDataset and decodes every frame)."""

from __future__ import annotations

import functools

import json
import shutil

import av
import numpy as np
import pytest

pq = pytest.importorskip("pyarrow.parquet")

from execution.cli import main  # noqa: E402
from formats.atomic import write_json_atomic  # noqa: E402
from formats.dataset import DatasetHeader, Segment, read_dataset  # noqa: E402
from formats.lerobot import (DEPTH_STEP_MM, TIMESTAMP_TOLERANCE_S, export_lerobot, import_lerobot,  # noqa: E402
                             quantise_depth)
from sim.depth import DepthWriter  # noqa: E402
from formats.states import EpisodeStates, StateSchema, write_states  # noqa: E402
from sim.video import write_video  # noqa: E402

FPS = 15
SCHEMA = StateSchema(("j1", "j2"), ("a1",), robot="toy")


def _toy_dataset(root, states=True, frames=(12, 9)):
    """Two tiny greeting-like episodes (a response overlapping the robot's action), 8x8 video."""
    labels, actors = ("sd", "reward", "response"), {"sd": "robot", "reward": "robot", "response": "human"}
    header = DatasetHeader(task="toy", labels=labels, actors=actors, fps=FPS, width=8, height=8, cameras=("cam",),
                           render_preset="fast", seed=1, episodes=len(frames), may_overlap=(("response", "sd"),),
                           states=SCHEMA if states else None)
    record = json.loads(json.dumps(header.to_json()))
    if not states:
        record["version"] = 2
    write_json_atomic(root / "dataset.json", record)
    rng = np.random.default_rng(0)
    for index, count in enumerate(frames):
        folder = root / "episodes" / f"{index:06d}"
        folder.mkdir(parents=True)
        segments = [Segment.from_times("sd", "robot", 0.1, 0.4, FPS), Segment.from_times("response", "human", 0.3, 0.5, FPS),
                    Segment.from_times("reward", "robot", 0.5, count / FPS, FPS)]
        write_json_atomic(folder / "segments.json", [s.to_json() for s in segments])
        write_video(folder / "video.mp4", (rng.integers(0, 255, (8, 8, 3), dtype=np.uint8) for _ in range(count)), FPS)
        meta = {"seed": index, "success": True, "duration_s": round(count / FPS, 6), "frames": count, "video": "video.mp4"}
        if states:
            values = rng.normal(size=(count, 5)).astype(np.float32)
            write_states(folder / "states.npz", EpisodeStates(values[:, :2], values[:, 2:4], values[:, 4:],
                                                              np.zeros((count, 0, 7), np.float32)))
            meta["states"] = "states.npz"
        write_json_atomic(folder / "meta.json", meta)
    return root


def _check_export(data, out):
    """The export read back: schema, frames against the videos, timestamps, sub-tasks against segments.json."""
    dataset = read_dataset(data)
    info = json.loads((out / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and isinstance(info["fps"], int) and info["fps"] == dataset.fps
    frames = pq.read_table(out / "data" / "chunk-000" / "file-000.parquet").to_pydict()
    episodes = pq.read_table(out / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pylist()
    features = info["features"]
    assert set(frames) == {k for k, f in features.items() if f["dtype"] != "video"}
    assert info["total_frames"] == len(frames["index"]) == sum(e.meta["frames"] for e in dataset.episodes)
    assert frames["index"] == list(range(info["total_frames"]))
    assert pq.read_table(out / "meta" / "tasks.parquet").to_pandas().index.tolist() == [dataset.task]
    stats = json.loads((out / "meta" / "stats.json").read_text())
    assert set(stats) == set(frames)
    keys = [k for k, f in features.items() if f["dtype"] == "video"]
    for (number, (episode, row)), key in ((item, key) for item in enumerate(zip(dataset.episodes, episodes))
                                          for key in keys):
        # A video file an episode, as many to a chunk as info.json's chunks_size, from time 0.
        assert (row[f"videos/{key}/chunk_index"], row[f"videos/{key}/file_index"]) == divmod(number, info["chunks_size"])
        assert row[f"videos/{key}/from_timestamp"] == 0 and row[f"videos/{key}/to_timestamp"] == row["length"] / info["fps"]
        video = out / info["video_path"].format(video_key=key, chunk_index=row[f"videos/{key}/chunk_index"],
                                                file_index=row[f"videos/{key}/file_index"])
        with av.open(str(video)) as container:
            times = [float(f.pts * f.time_base) for f in container.decode(video=0)]
        span = slice(row["dataset_from_index"], row["dataset_to_index"])
        assert row["length"] == episode.meta["frames"] == span.stop - span.start == len(times), "a video frame a row"
        assert frames["frame_index"][span] == list(range(row["length"]))
        expected = row[f"videos/{key}/from_timestamp"] + np.asarray(frames["timestamp"][span], dtype=np.float64)
        assert np.abs(np.asarray(times) - expected).max() < TIMESTAMP_TOLERANCE_S
        assert np.abs(np.diff(frames["timestamp"][span]) - 1 / info["fps"]).max() < TIMESTAMP_TOLERANCE_S
        assert row["sparse_subtask_names"] == [s.label for s in episode.segments]
        assert row["sparse_subtask_start_times"] == [s.start_s for s in episode.segments]
        assert row["sparse_subtask_end_times"] == [s.end_s for s in episode.segments]
        assert row["sparse_subtask_start_frames"] == [s.start_frame for s in episode.segments]
        assert row["sparse_subtask_end_frames"] == [s.end_frame for s in episode.segments]
    return info, frames, episodes


def test_tea_exports_to_lerobot_and_comes_back_with_the_same_segments_and_states(tiny_tea, tmp_path):
    out = tmp_path / "lerobot"
    summary = export_lerobot(tiny_tea, out, repo_id="tlfd/tea-tiny")
    assert summary.states and summary.episodes == 4
    info, frames, _ = _check_export(tiny_tea, out)
    assert info["robot_type"] == "yumi" and len(frames["observation.ee_pose"][0]) == 14
    assert info["features"]["observation.state"]["names"][0] == "yumi/left_joint_1"
    back = tmp_path / "back"
    import_lerobot(out, back)
    assert (back / "dataset.json").read_bytes() == (tiny_tea / "dataset.json").read_bytes()
    for episode in sorted((tiny_tea / "episodes").iterdir()):
        for name in ("segments.json", "states.npz", "meta.json", "video.mp4"):
            assert (back / "episodes" / episode.name / name).read_bytes() == (episode / name).read_bytes(), name
    assert len(read_dataset(back, media="decode").episodes) == 4


def test_depth_is_a_video_feature_of_8_bit_levels_and_its_npz_comes_back_byte_for_byte(tmp_path):
    """Depth (uint16 mm) as ``observation.images.depth``: a decoded frame is within a level of
    round(mm / 16) (0 to 4080 mm, clipped beyond), and the lossless depth.npz still round-trips.
    (A toy dataset: generating a greeting session with --depth takes 15 s on the dev machine.)"""
    data = _toy_dataset(tmp_path / "data")
    rng = np.random.default_rng(1)
    for folder in sorted((data / "episodes").iterdir()):
        meta = json.loads((folder / "meta.json").read_text())
        # A smooth ramp (a wall at 0.5-3 m), noise, and a patch beyond the range (clipped to 255).
        ramp = np.linspace(500, 3000, 8)[None, :] + rng.normal(0, 30, (meta["frames"], 8, 8))
        ramp[:, :2, :2] = 6000
        with DepthWriter(folder / "depth.npz", 8, 8) as writer:
            for frame in np.round(ramp).astype(np.uint16):
                writer.write(frame)
        write_json_atomic(folder / "meta.json", {**meta, "depth": "depth.npz"})
    # Without an encoder (formats encodes nothing itself), depth is only copied beside.
    assert export_lerobot(data, tmp_path / "plain").video_keys == ("observation.images.cam",)
    out = tmp_path / "lerobot"
    summary = export_lerobot(data, out, encode_video=functools.partial(write_video, crf=0))  # as tlfd export does
    assert summary.video_keys == ("observation.images.cam", "observation.images.depth")
    info, _, episodes = _check_export(data, out)  # both videos: a frame a row, timestamps
    feature = info["features"]["observation.images.depth"]
    assert feature["dtype"] == "video" and feature["shape"] == [8, 8, 3] and feature["info"]["video.is_depth_map"]
    assert feature["info"]["video.depth_range_mm"] == [0, 255 * DEPTH_STEP_MM]
    for row in episodes:
        number = row["episode_index"]
        with np.load(data / "episodes" / f"{number:06d}" / "depth.npz") as archive:
            depth = archive["depth_mm"]
        video = out / "videos" / "observation.images.depth" / "chunk-000" / f"file-{number:03d}.mp4"
        with av.open(str(video)) as container:
            decoded = np.stack([f.to_ndarray(format="rgb24") for f in container.decode(video=0)]).astype(int)
        assert len(decoded) == len(depth) == row["length"]
        assert np.abs(decoded - quantise_depth(depth)[..., None].astype(int)).max() <= 1
        assert decoded[:, :2, :2].min() >= 254  # beyond 4080 mm
        near = depth < 255 * DEPTH_STEP_MM
        assert np.abs(decoded[..., 0] * DEPTH_STEP_MM - depth.astype(int))[near].max() <= 1.5 * DEPTH_STEP_MM
    back = tmp_path / "back"
    import_lerobot(out, back)
    for folder in sorted((data / "episodes").iterdir()):
        assert (back / "episodes" / folder.name / "depth.npz").read_bytes() == (folder / "depth.npz").read_bytes()


def test_overlapping_subtasks_and_their_per_frame_index(tmp_path):
    data = _toy_dataset(tmp_path / "data")
    export_lerobot(data, tmp_path / "out")
    _, frames, episodes = _check_export(data, tmp_path / "out")
    first = frames["subtask_index"][:episodes[0]["length"]]
    # sd [0.1, 0.4) is frames 2-5, response [0.3, 0.5) frames 5-7, reward from frame 8: frame 5 has two.
    assert first[:9] == [-1, -1, 0, 0, 0, -1, 2, 2, 1]
    assert frames["observation.state"][0] == pytest.approx(np.load(data / "episodes/000000/states.npz")["joint_position"][0])


def test_a_version_2_dataset_exports_video_and_subtasks_only_and_says_so(tmp_path, capsys):
    data = _toy_dataset(tmp_path / "data", states=False)
    assert main(["export", "lerobot", str(data), str(tmp_path / "out")]) == 0
    assert capsys.readouterr().out.splitlines()[0] == \
        f"{data}: no per-frame states (a version 2 dataset): exported video and sub-tasks only"
    info, _, _ = _check_export(data, tmp_path / "out")
    assert "observation.state" not in info["features"] and "action" not in info["features"]


def test_an_existing_out_is_refused_without_overwrite(tmp_path, capsys):
    data = _toy_dataset(tmp_path / "data")
    out = tmp_path / "out"
    assert main(["export", "lerobot", str(data), str(out)]) == 0
    before = (out / "meta" / "info.json").stat().st_mtime_ns
    assert main(["export", "lerobot", str(data), str(out)]) == 2
    assert capsys.readouterr().err.splitlines() == [
        f"tlfd: error: {out}: exists; give --overwrite to replace it, or choose another OUT"]
    assert (out / "meta" / "info.json").stat().st_mtime_ns == before
    assert main(["export", "lerobot", str(data), str(out), "--overwrite"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data", "out"], "no temporary folder is left"


@pytest.mark.parametrize("edit, message", [
    (lambda info: info.update(fps=14.5), "fps must be a positive integer, got 14.5"),
    (lambda info: info.update(codebase_version="v2.1"), "codebase_version is 'v2.1'"),
    (None, "no such file"),
])
def test_bad_lerobot_input_is_one_line_naming_the_file_and_writes_nothing(tmp_path, capsys, edit, message):
    data = _toy_dataset(tmp_path / "data", frames=(9,))
    export_lerobot(data, tmp_path / "lr")
    info_path = tmp_path / "lr" / "meta" / "info.json"
    if edit is None:
        info_path.unlink()
    else:
        info = json.loads(info_path.read_text())
        edit(info)
        info_path.write_text(json.dumps(info))
    assert main(["import", "lerobot", str(tmp_path / "lr"), str(tmp_path / "back")]) == 2
    [line] = capsys.readouterr().err.splitlines()
    assert line.startswith(f"tlfd: error: {info_path}: ") and message in line
    assert not (tmp_path / "back").exists() and not (tmp_path / ".back.tmp").exists()


def test_episodes_without_subtask_labels_are_refused(tmp_path, capsys):
    data = _toy_dataset(tmp_path / "data", frames=(9,))
    export_lerobot(data, tmp_path / "lr")
    (tmp_path / "lr" / "meta" / "tlfd.json").unlink()  # a LeRobot dataset that is not one of our exports
    path = tmp_path / "lr" / "meta" / "episodes" / "chunk-000" / "file-000.parquet"
    table = pq.read_table(path)
    names = table.schema.get_field_index("sparse_subtask_names")
    import pyarrow as pa

    pq.write_table(table.set_column(names, "sparse_subtask_names", pa.array([[]], pa.list_(pa.string()))), path)
    assert main(["import", "lerobot", str(tmp_path / "lr"), str(tmp_path / "back")]) == 2
    assert "has no sub-task labels" in capsys.readouterr().err and not (tmp_path / "back").exists()


def _one_video_file(root):
    """Rewrite the export at ``root`` as lerobot's own writer lays it out: every episode's video in
    file-000, one after another (packets remuxed through ffmpeg's concat demuxer, as lerobot's
    concatenate_video_files does), each episode's from_timestamp where it starts."""
    import pyarrow as pa

    info = json.loads((root / "meta" / "info.json").read_text())
    [key] = [k for k, f in info["features"].items() if f["dtype"] == "video"]
    path = root / "meta" / "episodes" / "chunk-000" / "file-000.parquet"
    rows = pq.read_table(path).to_pylist()
    videos = [root / info["video_path"].format(video_key=key, chunk_index=r[f"videos/{key}/chunk_index"],
                                               file_index=r[f"videos/{key}/file_index"]) for r in rows]
    listing = root / "videos.ffconcat"
    listing.write_text("ffconcat version 1.0\n" + "".join(f"file '{v.resolve()}'\n" for v in videos))
    joined = root / "joined.mp4"
    with av.open(str(listing), format="concat", options={"safe": "0"}) as source, \
            av.open(str(joined), "w", format="mp4") as target:
        stream = target.add_stream_from_template(template=source.streams.video[0], opaque=True)
        stream.time_base = source.streams.video[0].time_base
        for packet in source.demux(source.streams.video[0]):
            if packet.dts is not None:
                packet.stream = stream
                target.mux(packet)
    for video in videos:
        video.unlink()
    joined.rename(videos[0])
    listing.unlink()
    start = 0.0
    for row in rows:
        row[f"videos/{key}/file_index"] = 0
        row[f"videos/{key}/from_timestamp"], row[f"videos/{key}/to_timestamp"] = start, start + row["length"] / info["fps"]
        start = row[f"videos/{key}/to_timestamp"]
    pq.write_table(pa.Table.from_pylist(rows), path)


def test_a_foreign_lerobot_dataset_imports_with_rules_from_its_segments(tmp_path):
    data = _toy_dataset(tmp_path / "data")
    export_lerobot(data, tmp_path / "lr")
    (tmp_path / "lr" / "meta" / "tlfd.json").unlink()
    _one_video_file(tmp_path / "lr")  # lerobot's own layout: the import cuts the one file by episode
    frames = [read_dataset(data).episodes[k].meta["frames"] for k in range(2)]
    shutil.rmtree(tmp_path / "data")
    summary = import_lerobot(tmp_path / "lr", tmp_path / "back", task="toy")
    dataset = read_dataset(tmp_path / "back")
    assert summary.states and dataset.header["may_overlap"] == [["response", "sd"]]
    assert dataset.actors == {"sd": "robot", "response": "robot", "reward": "robot"}
    for episode, count in zip(dataset.episodes, frames):
        with av.open(str(episode.path / "video.mp4")) as container:
            assert sum(1 for _ in container.decode(video=0)) == count


def test_validate_finds_states_of_the_wrong_shape_or_not_finite(tmp_path):
    from formats.dataset import inspect_dataset

    data = _toy_dataset(tmp_path / "data")
    bad = np.zeros((12, 2), np.float32)
    bad[3, 1] = np.nan
    write_states(data / "episodes/000000/states.npz", EpisodeStates(bad, bad, bad[:, :1], np.zeros((12, 0, 7), np.float32)))
    write_states(data / "episodes/000001/states.npz", EpisodeStates(*(np.zeros((8, 2), np.float32),) * 2,
                                                                    np.zeros((8, 1), np.float32), np.zeros((8, 0, 7), np.float32)))
    _, problems = inspect_dataset(data)
    assert any("000000/states.npz: 'joint_position' holds values that are not finite (first at frame 3)" in p
               for p in problems), problems
    assert any("000001/states.npz: 'joint_position' is float32[8, 2], expected float32[9, 2]" in p for p in problems)
