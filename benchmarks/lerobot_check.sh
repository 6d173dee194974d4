#!/usr/bin/env bash
# LeRobot itself loads an export of ours and decodes every frame (too heavy for CI: torch and
# lerobot in a venv of their own, several GB).
#
#   bash benchmarks/lerobot_check.sh LEROBOT_DIR [REPO_ID] [VENV]
#
# LEROBOT_DIR is a folder that `tlfd export lerobot DATA LEROBOT_DIR --repo-id REPO_ID` wrote.
# VENV (default .venv-lerobot) is made with python3.11 and lerobot 0.4.4 (0.6.x needs Python >= 3.12
# and torch < 2.12; 0.4.x needs torch < 2.11, so torch 2.9.1 and torchvision 0.24.1 from PyPI).
# The check runs with HF_HUB_OFFLINE=1: nothing is fetched from the hub, the dataset is read from
# LEROBOT_DIR only. It prints the features, every episode's frame count, and the largest gap
# between each frame's timestamp and frame_index / fps (lerobot itself refuses a decoded frame
# further than 1e-4 s from its query). VIDEO_BACKEND (default pyav) picks lerobot's decoder:
# torchcodec, its default, needs FFmpeg's shared libraries on the system (apt-get install ffmpeg).
set -euo pipefail
root="${1:?usage: lerobot_check.sh LEROBOT_DIR [REPO_ID] [VENV]}"
repo_id="${2:-$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["repo_id"])' "$root/meta/tlfd.json")}"
venv="${3:-.venv-lerobot}"
if [ ! -x "$venv/bin/python" ]; then
  python3.11 -m venv "$venv"
  "$venv/bin/pip" install --quiet "lerobot==0.4.4" "torch==2.9.1" "torchvision==0.24.1"
fi
HF_HUB_OFFLINE=1 "$venv/bin/python" - "$root" "$repo_id" "${VIDEO_BACKEND:-pyav}" <<'PY'
import sys
import time

import numpy as np
from lerobot.datasets.lerobot_dataset import LeRobotDataset
import lerobot

root, repo_id, backend = sys.argv[1], sys.argv[2], sys.argv[3]
start = time.perf_counter()
dataset = LeRobotDataset(repo_id, root=root, video_backend=backend)
print(f"lerobot {lerobot.__version__}: {repo_id} at {root}: {dataset.num_episodes} episodes, "
      f"{dataset.num_frames} frames at {dataset.fps} fps, video backend {dataset.video_backend}")
print("features:", {k: (v["dtype"], tuple(v["shape"])) for k, v in dataset.features.items()})
keys = dataset.meta.video_keys
counts, worst = {}, 0.0
for index in range(len(dataset)):
    item = dataset[index]
    for key in keys:
        frame = item[key]
        assert frame.shape[0] == 3 and frame.dtype.is_floating_point, (key, frame.shape, frame.dtype)
    episode = int(item["episode_index"])
    counts[episode] = counts.get(episode, 0) + 1
    worst = max(worst, abs(float(item["timestamp"]) - int(item["frame_index"]) / dataset.fps))
    if index == 0:
        print("first frame:", {k: (tuple(v.shape), str(v.dtype)) for k, v in item.items() if hasattr(v, "shape")},
              "task:", item["task"])
lengths = [int(n) for n in dataset.meta.episodes["length"]]
assert [counts[e] for e in sorted(counts)] == lengths, (counts, lengths)
names = dataset.meta.episodes["sparse_subtask_names"]
print(f"decoded {len(dataset)} frames of {len(keys)} video key(s) in {time.perf_counter() - start:.1f} s; "
      f"frames per episode {lengths}; largest timestamp gap from frame_index/fps {worst:.2e} s; "
      f"episode 0's sub-tasks {list(names[0])}")
print("OK")
PY
