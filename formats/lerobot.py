"""LeRobot's dataset format (v3.0), to and from ours: :func:`export_lerobot` and :func:`import_lerobot`.

The layout follows lerobot's own reader (``lerobot/datasets/lerobot_dataset.py``, v0.4.x): every
episode's frames in one data file, and each episode's video in a file of its own, as v3.0 allows
(an episode's row names its video file by ``chunk_index`` and ``file_index``)::

    OUT/meta/info.json                          codebase_version "v3.0", fps, features, totals, paths
    OUT/meta/tasks.parquet                      the task string (index) and its task_index
    OUT/meta/stats.json                         min, max, mean, std, count of each numeric feature
    OUT/meta/episodes/chunk-000/file-000.parquet  an episode a row: its frames, files and timestamps,
                                                the sub-tasks as SARM's columns (sparse_subtask_names,
                                                _start_times, _end_times, _start_frames, _end_frames)
    OUT/data/chunk-000/file-000.parquet         a frame a row: timestamp, frame_index, episode_index,
                                                index, task_index, subtask_index, observation.state,
                                                observation.velocity, action, [observation.ee_pose]
    OUT/videos/observation.images.CAMERA/chunk-CCC/file-FFF.mp4  episode e's video, CCC, FFF = divmod(e, 1000)
    OUT/videos/observation.images.depth/chunk-CCC/file-FFF.mp4   where every episode has depth: its 8-bit video
    OUT/meta/tlfd.json, OUT/audio/, OUT/depth/  ours, which lerobot ignores (see below)

Videos are copied, never re-encoded or remuxed: episode ``e``'s MP4 (H.264, its first frame at
time 0) becomes file ``e % chunks_size`` of chunk ``e // chunks_size``, as lerobot's
``update_chunk_file_indices`` counts files; its ``from_timestamp`` is 0 and its ``to_timestamp``
its frames over the fps. Sub-task frames are ours, end exclusive (``start_frame`` is the first
frame at or after ``start_s``); SARM's intervals may overlap, as the greeting's response does
with the robot's actions. ``subtask_index`` is the index in ``meta/tlfd.json``'s labels of the
one sub-task active at a frame, or -1 where none or several are.

Depth (an episode's ``depth.npz``, uint16 millimetres) becomes the video feature
``observation.images.depth`` (``video.is_depth_map`` true), encoded once by the caller's
``encode_video`` (``tlfd export`` passes :func:`sim.video.write_video`, deterministic x264, at crf
0; ``formats`` encodes nothing itself, and without an encoder depth is only copied beside): each
frame quantised to 8 bits over 0 to
:data:`DEPTH_RANGE_MM` millimetres, :data:`DEPTH_STEP_MM` a level (``round(mm / 16)``, beyond the
range 255), grey in all three channels. x264 at crf 0 is lossless in YUV, but RGB to limited-range
YUV and back moves a level by up to one, so a decoded channel is within a level of ``round(mm / 16)``
and times 16 within 24 mm of the depth below 4080 mm (``info.json``'s ``video.depth_range_mm`` and
``video.depth_step_mm`` say so).
The lossless ``depth.npz`` is copied beside as well (``depth/chunk-000/episode_EEEEEE.npz``), which
:func:`import_lerobot` copies back. LeRobot has no audio feature: the greeting's sound goes beside,
``audio/chunk-000/episode_EEEEEE.wav`` (16 kHz mono as in our dataset). ``meta/tlfd.json``
holds our ``dataset.json`` and an episode's ``meta.json`` is its ``tlfd_meta`` column, so that
:func:`import_lerobot` gives back the same dataset: the same segments, states, meta and media.

pyarrow writes and reads the parquet files (``pip install 'temporal-lfd[lerobot]'``).
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass
from fractions import Fraction
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from formats.atomic import write_json_atomic
from formats.dataset import Dataset, Segment, episode_dir, read_dataset, read_json
from formats.errors import DatasetError, UserError
from formats.states import STATES_FILE, EpisodeStates, StateSchema, read_states, write_states

CODEBASE_VERSION = "v3.0"
CHUNKS_SIZE = 1000  # lerobot's DEFAULT_CHUNK_SIZE, files a chunk
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-000/file-000.parquet"
DEPTH_STEP_MM = 16  # millimetres a level of the depth video: 0..255 covers 0..4080 mm
DEPTH_RANGE_MM = (0, 255 * DEPTH_STEP_MM)  # the greeting's room is within 2.9 m; farther clips to 255
DEPTH_KEY = "observation.images.depth"
TIMESTAMP_TOLERANCE_S = 1e-4  # lerobot's tolerance_s against 1/fps
SUBTASK_COLUMNS = ("names", "start_times", "end_times", "start_frames", "end_frames")
STATE_FEATURES = {"observation.state": "joint_position", "observation.velocity": "joint_velocity",
                  "action": "action", "observation.ee_pose": "end_effector_pose"}


def _pyarrow():
    try:
        import pyarrow
        import pyarrow.parquet
    except ModuleNotFoundError:
        raise UserError("the LeRobot format needs pyarrow: pip install 'temporal-lfd[lerobot]'") from None
    return pyarrow


def video_key(camera: str) -> str:
    return f"observation.images.{camera}"


@dataclass(frozen=True)
class ExportSummary:
    """What :func:`export_lerobot` wrote."""

    out: Path
    episodes: int
    frames: int
    video_keys: tuple[str, ...]
    states: bool  # false: a dataset without per-frame states (version 2): video and sub-tasks only


def _state_names(schema: StateSchema) -> dict[str, list[str]]:
    return {"observation.state": list(schema.joints), "observation.velocity": list(schema.joints),
            "action": list(schema.actions),
            "observation.ee_pose": [f"{site}.{field}" for site in schema.end_effectors
                                    for field in ("x", "y", "z", "qw", "qx", "qy", "qz")]}


def _features(dataset: Dataset, schema: StateSchema | None, cameras: list[str], depth: bool) -> dict[str, Any]:
    header = dataset.header
    features: dict[str, Any] = {}
    for key in [video_key(camera) for camera in cameras] + ([DEPTH_KEY] if depth else []):
        features[key] = {
            "dtype": "video", "shape": [header["height"], header["width"], 3], "names": ["height", "width", "channels"],
            "info": {"video.height": header["height"], "video.width": header["width"], "video.codec": "h264",
                     "video.pix_fmt": "yuv444p", "video.is_depth_map": key == DEPTH_KEY, "video.fps": int(dataset.fps),
                     "video.channels": 3, "has_audio": False}}
    if depth:
        features[DEPTH_KEY]["info"].update({
            "video.depth_unit": "mm", "video.depth_range_mm": list(DEPTH_RANGE_MM), "video.depth_step_mm": DEPTH_STEP_MM,
            "video.depth_encoding": f"each channel round(mm / {DEPTH_STEP_MM}), clipped to 255; mm = value * "
                                    f"{DEPTH_STEP_MM} (within a level: RGB to limited-range YUV444, x264 crf 0)"})
    if schema is not None:
        for key, names in _state_names(schema).items():
            if names:
                features[key] = {"dtype": "float32", "shape": [len(names)], "names": names}
    for key, dtype in (("timestamp", "float32"), ("frame_index", "int64"), ("episode_index", "int64"),
                       ("index", "int64"), ("task_index", "int64")):
        features[key] = {"dtype": dtype, "shape": [1], "names": None}
    features["subtask_index"] = {"dtype": "int64", "shape": [1], "names": list(dataset.labels)}
    return features


def _depth_name(meta: dict[str, Any]) -> str | None:
    name = meta.get("depth")
    return name if isinstance(name, str) else None


def quantise_depth(depth_mm: np.ndarray) -> np.ndarray:
    """uint16 millimetres as the depth video's 8-bit levels: ``round(mm / DEPTH_STEP_MM)``, at most 255."""
    return np.minimum((depth_mm.astype(np.uint32) + DEPTH_STEP_MM // 2) // DEPTH_STEP_MM, 255).astype(np.uint8)


def depth_frames(path: Path):
    """The ``(H, W)`` uint16 frames of a ``depth.npz``'s ``depth_mm``, one at a time (the archive's
    member read as it is inflated, so memory stays at a frame)."""
    import zipfile

    with zipfile.ZipFile(path) as archive, archive.open("depth_mm.npy") as member:
        major, _ = np.lib.format.read_magic(member)
        read_header = np.lib.format.read_array_header_1_0 if major == 1 else np.lib.format.read_array_header_2_0
        shape, fortran, dtype = read_header(member)
        if dtype != np.uint16 or fortran or len(shape) != 3:
            raise DatasetError(f"{path}: depth_mm is {dtype}{list(shape)}, expected C-ordered uint16 (frames, H, W)")
        size = shape[1] * shape[2] * 2
        for _ in range(shape[0]):
            raw = member.read(size)
            if len(raw) != size:
                raise DatasetError(f"{path}: depth_mm ends before its {shape[0]} frames")
            yield np.frombuffer(raw, dtype=dtype).reshape(shape[1:])


# What encodes the depth video: ``encode(path, frames, fps)`` writes the (H, W, 3) uint8 frames as an
# MP4 at ``path`` (losslessly where it can); ``tlfd export`` passes sim.video.write_video at crf 0.
VideoEncoder = Callable[[Path, Iterator[np.ndarray], int], Any]


def write_depth_video(source: Path, target: Path, fps: int, encode: VideoEncoder) -> int:
    """Encode ``source`` (a ``depth.npz``) as the depth feature's video at ``target`` (see the module
    docstring); returns its frames."""
    count = 0

    def frames() -> Iterator[np.ndarray]:
        nonlocal count
        for frame in depth_frames(source):
            count += 1
            yield np.repeat(quantise_depth(frame)[:, :, None], 3, axis=2)

    try:
        encode(target, frames(), fps)
    except StopIteration:  # an encoder that takes the first frame of none
        count = 0
    if not count:
        raise DatasetError(f"{source}: holds no depth frames")
    return count


def _subtask_index(segments: tuple[Segment, ...], labels: tuple[str, ...], frames: int) -> np.ndarray:
    """Each frame's one active sub-task (its index in ``labels``), or -1 where none or several are."""
    active = np.zeros(frames, dtype=np.int64)
    index = np.full(frames, -1, dtype=np.int64)
    for segment in segments:
        span = slice(segment.start_frame, min(segment.end_frame, frames))
        active[span] += 1
        index[span] = labels.index(segment.label)
    index[active != 1] = -1
    return index


def _stats(columns: dict[str, np.ndarray]) -> dict[str, dict[str, Any]]:
    """Each column's min, max, mean, std (per dimension) and count, as lerobot's ``meta/stats.json``
    holds them: all columns side by side in float64, one reduction of each kind."""
    flat = [values.reshape(len(values), -1) for values in columns.values()]
    matrix = np.concatenate(flat, axis=1, dtype=np.float64)
    mean = matrix.mean(0)
    # The variance from the mean square (einsum makes no temporary the size of the table, which
    # costs more than all the reductions); in float64 the cancellation is far below float32's step.
    variance = np.einsum("ij,ij->j", matrix, matrix) / len(matrix) - mean * mean
    reduced = {"min": matrix.min(0), "max": matrix.max(0), "mean": mean, "std": np.sqrt(np.maximum(variance, 0))}
    edges = np.cumsum([0] + [part.shape[1] for part in flat]).tolist()
    return {key: {**{name: values[start:end].tolist() for name, values in reduced.items()}, "count": [len(matrix)]}
            for key, start, end in zip(columns, edges, edges[1:])}


def _tasks_table(pa, task: str):
    """``meta/tasks.parquet``'s table as lerobot writes it (``DataFrame.to_parquet``: the task strings
    are the index, which pandas reads back from the "pandas" schema metadata), made without pandas."""
    index = "__index_level_0__"
    pandas = {"index_columns": [index], "column_indexes": [], "columns": [
        {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64",
         "metadata": None},
        {"name": None, "field_name": index, "pandas_type": "unicode", "numpy_type": "object", "metadata": None}]}
    return pa.table({"task_index": pa.array([0], pa.int64()), index: pa.array([task], pa.string())},
                    metadata={"pandas": json.dumps(pandas)})


def _prepare_out(out: Path, overwrite: bool) -> Path:
    """The temporary folder beside ``out`` to write into; ``out`` itself is refused when it holds
    something, unless ``overwrite`` is given and it is a LeRobot dataset (or empty)."""
    if out.exists():
        if not out.is_dir():
            raise UserError(f"{out}: exists and is not a folder")
        if any(out.iterdir()):
            if not overwrite:
                raise UserError(f"{out}: exists; give --overwrite to replace it, or choose another OUT")
            if not (out / "meta" / "info.json").is_file():
                raise UserError(f"{out}: not a LeRobot dataset (no meta/info.json); --overwrite replaces only those")
    tmp = out.with_name(f".{out.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / "meta").mkdir(parents=True)
    return tmp


def _move_into_place(tmp: Path, out: Path) -> None:
    old = out.with_name(f".{out.name}.old")
    if out.exists():
        shutil.rmtree(old, ignore_errors=True)
        os.replace(out, old)
    os.replace(tmp, out)
    shutil.rmtree(old, ignore_errors=True)


def video_file(episode: int) -> tuple[int, int]:
    """The ``(chunk_index, file_index)`` of episode ``episode``'s video: a file an episode,
    :data:`CHUNKS_SIZE` files a chunk."""
    return divmod(episode, CHUNKS_SIZE)


def export_lerobot(data: str | Path, out: str | Path, repo_id: str | None = None,
                   overwrite: bool = False, encode_video: VideoEncoder | None = None) -> ExportSummary:
    """Write the dataset at ``data`` as a LeRobot v3.0 dataset at ``out`` (see the module docstring).

    ``out`` is written into a temporary folder beside it and renamed when complete; an ``out`` that
    holds something is refused unless ``overwrite``. A dataset without per-frame states (version 2)
    exports its video and sub-tasks only (:attr:`ExportSummary.states` false). ``encode_video``
    encodes the depth feature's video (:data:`VideoEncoder`); without it, depth is only copied beside."""
    pa = _pyarrow()
    import pyarrow.parquet as pq

    dataset = read_dataset(data, media="none")
    header = dataset.header
    out = Path(out)
    if not float(dataset.fps).is_integer():
        raise DatasetError(f"{dataset.root / 'dataset.json'}: fps {dataset.fps} is not an integer; LeRobot needs one")
    fps = int(dataset.fps)
    schema = StateSchema.from_json(header["states"], str(dataset.root / "dataset.json")) if "states" in header else None
    camera = header["cameras"][0] if header.get("cameras") else "camera"
    key = video_key(camera)
    # A video feature is in every episode or none: depth where every episode has it (else beside only).
    depth = (encode_video is not None and bool(dataset.episodes)
             and all(_depth_name(e.meta) for e in dataset.episodes) and key != DEPTH_KEY)
    keys = (key, DEPTH_KEY) if depth else (key,)
    tmp = _prepare_out(out, overwrite)
    try:
        parts: dict[str, list[np.ndarray]] = {}
        rows = []
        total = 0
        for number, episode in enumerate(dataset.episodes):
            frames = int(episode.meta["frames"])
            states = read_states(episode.path, header, episode.meta) if schema is not None else None
            per_frame = {
                "timestamp": (np.arange(frames) / fps).astype(np.float32), "frame_index": np.arange(frames),
                "episode_index": np.full(frames, number), "index": np.arange(total, total + frames),
                "task_index": np.zeros(frames, dtype=np.int64),
                "subtask_index": _subtask_index(episode.segments, dataset.labels, frames)}
            if states is not None:
                for feature, name in STATE_FEATURES.items():
                    values = getattr(states, name)
                    if values.size or feature != "observation.ee_pose":
                        per_frame[feature] = values.reshape(frames, -1)
            for feature, values in per_frame.items():
                parts.setdefault(feature, []).append(values)
            chunk, file = video_file(number)
            files = {}
            for name in keys:
                files.update({f"videos/{name}/chunk_index": chunk, f"videos/{name}/file_index": file,
                              f"videos/{name}/from_timestamp": 0.0, f"videos/{name}/to_timestamp": frames / fps})
            rows.append({
                "episode_index": number, "tasks": [dataset.task], "length": frames,
                "data/chunk_index": 0, "data/file_index": 0,
                "dataset_from_index": total, "dataset_to_index": total + frames, **files,
                "meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0,
                "sparse_subtask_names": [s.label for s in episode.segments],
                "sparse_subtask_start_times": [s.start_s for s in episode.segments],
                "sparse_subtask_end_times": [s.end_s for s in episode.segments],
                "sparse_subtask_start_frames": [s.start_frame for s in episode.segments],
                "sparse_subtask_end_frames": [s.end_frame for s in episode.segments],
                "success": episode.success, "tlfd_episode": episode.index,
                "tlfd_meta": json.dumps(episode.meta)})
            video = tmp / VIDEO_PATH.format(video_key=key, chunk_index=chunk, file_index=file)
            if file == 0:
                video.parent.mkdir(parents=True)
            shutil.copyfile(episode.path / episode.meta.get("video", "video.mp4"), video)
            if depth:
                target = tmp / VIDEO_PATH.format(video_key=DEPTH_KEY, chunk_index=chunk, file_index=file)
                source = episode.path / _depth_name(episode.meta)
                if write_depth_video(source, target, fps, encode_video) != frames:
                    raise DatasetError(f"{source}: depth frames differ from meta.json's {frames}")
            for kind, field, suffix in (("audio", "audio", ".wav"), ("depth", "depth", ".npz")):
                name = episode.meta.get(field)
                name = name.get("file") if isinstance(name, dict) else name
                if isinstance(name, str):
                    target = tmp / kind / "chunk-000" / f"episode_{number:06d}{suffix}"
                    target.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(episode.path / name, target)
            total += frames

        columns = {feature: np.concatenate(values) for feature, values in parts.items()}
        table = {feature: pa.array(values) if values.ndim == 1 else
                 pa.FixedSizeListArray.from_arrays(pa.array(values.ravel()), values.shape[1])
                 for feature, values in columns.items()}
        data_path = tmp / DATA_PATH.format(chunk_index=0, file_index=0)
        data_path.parent.mkdir(parents=True)
        pq.write_table(pa.table(table), data_path)
        episodes_path = tmp / EPISODES_PATH
        episodes_path.parent.mkdir(parents=True)
        pq.write_table(pa.Table.from_pylist(rows), episodes_path)
        pq.write_table(_tasks_table(pa, dataset.task), tmp / "meta" / "tasks.parquet")

        # Plain writes: the folder is renamed into place whole. stats.json compact, as json.dumps
        # with an indent runs in Python (slower than computing the stats).
        (tmp / "meta" / "stats.json").write_text(json.dumps(_stats(columns)) + "\n")
        (tmp / "meta" / "info.json").write_text(json.dumps({
            "codebase_version": CODEBASE_VERSION, "robot_type": schema.robot if schema is not None else None,
            "total_episodes": len(rows), "total_frames": total, "total_tasks": 1, "chunks_size": CHUNKS_SIZE,
            "data_files_size_in_mb": 100, "video_files_size_in_mb": 200, "fps": fps,
            "splits": {"train": f"0:{len(rows)}"}, "data_path": DATA_PATH, "video_path": VIDEO_PATH,
            "features": _features(dataset, schema, [camera], depth)}, indent=2) + "\n")
        (tmp / "meta" / "tlfd.json").write_text(json.dumps({"repo_id": repo_id or f"tlfd/{dataset.task}",
                                                            "camera": camera, "dataset": header}, indent=2) + "\n")
        _move_into_place(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return ExportSummary(out, len(rows), total, keys, schema is not None)


def read_info(root: Path) -> dict[str, Any]:
    """``meta/info.json`` of a LeRobot dataset, checked for what :func:`import_lerobot` needs."""
    path = root / "meta" / "info.json"
    info = read_json(path, UserError)
    if not isinstance(info, dict):
        raise UserError(f"{path}: expected a JSON object")
    version = info.get("codebase_version")
    if version != CODEBASE_VERSION:
        raise UserError(f"{path}: codebase_version is {version!r}; this reader knows {CODEBASE_VERSION!r} "
                        "(lerobot's convert_dataset_v21_to_v30 converts older datasets)")
    fps = info.get("fps")
    if isinstance(fps, bool) or not (isinstance(fps, int) or (isinstance(fps, float) and fps.is_integer())) \
            or fps <= 0:
        raise UserError(f"{path}: fps must be a positive integer, got {fps!r}")
    if not isinstance(info.get("features"), dict):
        raise UserError(f"{path}: missing field 'features'")
    return info


@dataclass(frozen=True)
class ImportSummary:
    """What :func:`import_lerobot` wrote."""

    out: Path
    episodes: int
    frames: int
    states: bool  # false: the LeRobot dataset has no observation.state, observation.velocity and action


def _read_table(paths: list[Path], what: str, root: Path):
    import pyarrow.parquet as pq

    if not paths:
        raise UserError(f"{root / what}: no parquet file (not a LeRobot v3.0 dataset?)")
    try:
        tables = [pq.read_table(path) for path in paths]
    except OSError as error:
        raise UserError(f"{paths[0]}: not a readable parquet file ({error})") from None
    import pyarrow as pa

    return pa.concat_tables(tables, promote_options="default").to_pylist()


def _segments(row: dict[str, Any], fps: float, actors: dict[str, str], path: Path) -> list[Segment]:
    names = row.get("sparse_subtask_names")
    where = f"{path}: episode {row.get('episode_index')}"
    if not names:
        raise UserError(f"{where} has no sub-task labels (no sparse_subtask_names); label its sub-tasks first "
                        "(lerobot's SARM subtask annotation writes these columns), or label a few episodes and "
                        "let tlfd segment find the others' after the import")
    starts, ends = row.get("sparse_subtask_start_times"), row.get("sparse_subtask_end_times")
    if not (isinstance(starts, list) and isinstance(ends, list) and len(starts) == len(ends) == len(names)):
        raise UserError(f"{where}: sparse_subtask_start_times and _end_times must hold one time for each of its "
                        f"{len(names)} sub-tasks")
    segments = [Segment.from_times(name, actors.get(name, "robot"), float(start), float(end), fps)
                for name, start, end in zip(names, starts, ends)]
    return sorted(segments, key=lambda s: (s.start_s, s.label))


def _derived_header(root: Path, rows: list[dict[str, Any]], segments: list[list[Segment]], info: dict[str, Any],
                    camera: str, schema: StateSchema | None, task: str | None) -> dict[str, Any]:
    """``dataset.json`` for a LeRobot dataset that is not one of our exports: its labels in the order
    they first occur, each the robot's, and the label rules that its segments need."""
    from formats.dataset import DatasetHeader

    labels = list(dict.fromkeys(s.label for episode in segments for s in episode))
    repeat, overlap = set(), set()
    for episode in segments:
        seen = [s.label for s in episode]
        repeat |= {label for label in seen if seen.count(label) > 1}
        overlap |= {tuple(sorted((a.label, b.label))) for i, a in enumerate(episode) for b in episode[i + 1:]
                    if a.label != b.label and b.start_s < a.end_s - 1e-9}
    shape = info["features"].get(camera, {}).get("shape", [0, 0, 3])
    header = DatasetHeader(
        task=task or root.resolve().name, labels=tuple(labels), actors=dict.fromkeys(labels, "robot"),
        fps=int(info["fps"]), width=int(shape[1]), height=int(shape[0]),
        cameras=(camera.removeprefix("observation.images."),), render_preset="recorded", seed=0,
        episodes=len(rows), may_repeat=tuple(sorted(repeat)), may_overlap=tuple(sorted(overlap)), states=schema,
        extra={"source": {"format": "lerobot", "codebase_version": CODEBASE_VERSION, "path": str(root.resolve()),
                          "robot_type": info.get("robot_type")}})
    return json.loads(json.dumps(header.to_json()))


def _foreign_schema(features: dict[str, Any]) -> StateSchema | None:
    """The states a LeRobot dataset's features hold, where it has positions, velocities and actions."""
    if not all(key in features for key in ("observation.state", "observation.velocity", "action")):
        return None

    def names(key: str, count_of: str | None = None) -> tuple[str, ...]:
        listed = features[key].get("names")
        listed = listed if isinstance(listed, list) else []
        count = int(np.prod(features[count_of or key]["shape"]))
        return tuple(map(str, listed)) if len(listed) == count else tuple(f"{key}.{i}" for i in range(count))

    poses = names("observation.ee_pose") if "observation.ee_pose" in features else ()
    return StateSchema(names("observation.state"), names("action"),
                       tuple(dict.fromkeys(p.rsplit(".", 1)[0] for p in poses)))


def split_video(source: Path, spans: list[tuple[float, float]], targets: list[Path]) -> list[int]:
    """Remux the packets of each ``(from, to)`` span of ``source`` (seconds) into its target, each
    starting at time 0 (no re-encoding); returns the packets each target got. A span must start
    on a key frame, as each episode's does in lerobot's files (encoded alone, then concatenated)."""
    import av

    counts = [0] * len(spans)
    with av.open(str(source)) as container:
        stream = container.streams.video[0]
        base = stream.time_base
        packets: list[list[Any]] = [[] for _ in spans]
        starts = [int(round(Fraction(start).limit_denominator(10**6) / base)) for start, _ in spans]
        ends = [int(round(Fraction(end).limit_denominator(10**6) / base)) for _, end in spans]
        for packet in container.demux(stream):
            if packet.pts is None:
                continue
            for k, (start, end) in enumerate(zip(starts, ends)):
                if start <= packet.pts < end:
                    packets[k].append(packet)
                    break
        for k, (target, chosen) in enumerate(zip(targets, packets)):
            if chosen and not min(chosen, key=lambda p: p.pts).is_keyframe:
                raise UserError(f"{source}: episode {k}'s video does not start on a key frame; it cannot be "
                                "cut without re-encoding")
            with av.open(str(target), "w", format="mp4") as out:
                stream_out = out.add_stream_from_template(template=stream, opaque=True)
                stream_out.time_base = base
                for packet in chosen:
                    packet.pts -= starts[k]
                    packet.dts -= starts[k]
                    packet.stream = stream_out
                    out.mux(packet)
            counts[k] = len(chosen)
    return counts


def import_lerobot(source: str | Path, out: str | Path, camera: str | None = None,
                   task: str | None = None) -> ImportSummary:
    """Write the LeRobot v3.0 dataset at ``source``, whose episodes carry SARM sub-task columns, as
    our dataset at ``out`` (written into a temporary folder beside it, then renamed).

    ``camera``: the video feature that becomes ``video.mp4`` (default: the first). ``task``: the
    dataset's task name (default: the folder's name). One of our exports comes back as it was
    (``meta/tlfd.json``); another LeRobot dataset gets every label as the robot's, the label rules
    its segments need, and states where it has positions, velocities and actions. A video file of
    one episode (as our export writes them) is copied; a file of several is cut by :func:`split_video`."""
    _pyarrow()
    root, out = Path(source), Path(out)
    if not root.is_dir():
        raise UserError(f"{root}: no such LeRobot dataset folder")
    info = read_info(root)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise UserError(f"{out}: exists; choose another DATA folder")
    fps = int(info["fps"])
    ours_path = root / "meta" / "tlfd.json"
    ours = read_json(ours_path, UserError) if ours_path.is_file() else None
    videos = [key for key, feature in info["features"].items() if feature.get("dtype") == "video"]
    camera = camera or (video_key(ours["camera"]) if ours else (videos[0] if videos else None))
    if camera not in videos:
        raise UserError(f"{root / 'meta' / 'info.json'}: no video feature {camera!r} (has {videos or 'none'})")
    episodes_path = sorted((root / "meta" / "episodes").glob("*/*.parquet"))
    rows = sorted(_read_table(episodes_path, "meta/episodes", root), key=lambda r: r["episode_index"])
    frames_rows = _read_table(sorted((root / "data").glob("*/*.parquet")), "data", root)
    header = ours["dataset"] if ours else None
    actors = header["actors"] if header else {}
    segments = [_segments(row, fps, actors, episodes_path[0]) for row in rows]
    schema = StateSchema.from_json(header["states"], str(ours_path)) if header and "states" in header else \
        (None if header else _foreign_schema(info["features"]))
    if header is None:
        header = _derived_header(root, rows, segments, info, camera, schema, task)
    tmp = out.with_name(f".{out.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / "episodes").mkdir(parents=True)
    try:
        by_episode: dict[int, list[dict[str, Any]]] = {}
        for frame in frames_rows:
            by_episode.setdefault(int(frame["episode_index"]), []).append(frame)
        spans, targets, total = [], [], 0
        for number, (row, episode_segments) in enumerate(zip(rows, segments)):
            index = int(row.get("tlfd_episode", number))
            folder = episode_dir(tmp, index)
            folder.mkdir()
            frames = sorted(by_episode.get(int(row["episode_index"]), []), key=lambda f: f["frame_index"])
            if len(frames) != row["length"]:
                raise UserError(f"{episodes_path[0]}: episode {row['episode_index']} has length {row['length']}, "
                                f"but the data files hold {len(frames)} of its frames")
            meta = json.loads(row["tlfd_meta"]) if ours and row.get("tlfd_meta") else {
                "success": bool(row.get("success", True)), "duration_s": round(len(frames) / fps, 6),
                "frames": len(frames), "video": "video.mp4", "lerobot_episode_index": int(row["episode_index"])}
            if schema is not None:
                meta["states"] = STATES_FILE
                write_states(folder / STATES_FILE, _states_of(frames, schema))
            for kind, key, suffix in (("audio", "audio", ".wav"), ("depth", "depth", ".npz")):
                side = root / kind / "chunk-000" / f"episode_{int(row['episode_index']):06d}{suffix}"
                name = meta.get(key)
                name = name.get("file") if isinstance(name, dict) else name
                if ours and isinstance(name, str) and side.is_file():
                    shutil.copyfile(side, folder / name)
            write_json_atomic(folder / "segments.json", [s.to_json() for s in episode_segments])
            write_json_atomic(folder / "meta.json", meta)
            spans.append((float(row[f"videos/{camera}/from_timestamp"]), float(row[f"videos/{camera}/to_timestamp"])))
            targets.append(folder / meta.get("video", "video.mp4"))
            total += len(frames)
        files = {(row[f"videos/{camera}/chunk_index"], row[f"videos/{camera}/file_index"]) for row in rows}
        for chunk, file in sorted(files):
            chosen = [k for k, row in enumerate(rows)
                      if (row[f"videos/{camera}/chunk_index"], row[f"videos/{camera}/file_index"]) == (chunk, file)]
            video = root / info.get("video_path", VIDEO_PATH).format(video_key=camera, chunk_index=chunk, file_index=file)
            if not video.is_file():
                raise UserError(f"{video}: missing (meta/episodes names it)")
            if len(chosen) == 1 and spans[chosen[0]][0] == 0:
                shutil.copyfile(video, targets[chosen[0]])  # a file of one episode, as our export writes
            else:
                split_video(video, [spans[k] for k in chosen], [targets[k] for k in chosen])
        write_json_atomic(tmp / "dataset.json", header)
        read_dataset(tmp)  # what we wrote, checked as any reader checks it
        if out.exists():
            out.rmdir()
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return ImportSummary(out, len(rows), total, schema is not None)


def _states_of(frames: list[dict[str, Any]], schema: StateSchema) -> EpisodeStates:
    def column(key: str, width: int) -> np.ndarray:
        if not frames or key not in frames[0]:
            return np.zeros((len(frames), width), dtype=np.float32)
        return np.asarray([f[key] for f in frames], dtype=np.float32).reshape(len(frames), width)

    joints = len(schema.joints)
    return EpisodeStates(column("observation.state", joints), column("observation.velocity", joints),
                         column("action", len(schema.actions)),
                         column("observation.ee_pose", 7 * len(schema.end_effectors))
                         .reshape(len(frames), len(schema.end_effectors), 7))
