"""The perturbation pictures of ``docs/perturb/``: per task, a strip of levels 0 to 3 of one seed,
and one PNG per axis at level 3 (a still, or the task's own picture for the axes a still cannot
show: a frame with the occluder or the bystander passing, a spectrogram beside the unperturbed
one for the sound's axes).

    python -m sim.perturb_pictures --out docs/perturb [--seed 3]

Axes of timing and dynamics (modality behaviour or physics) change no single picture (their values
are in each ``meta.json``); they get none.
"""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from sim.perturb import parse_spec, task_axes
from sim.rendering import write_png
from sim.stills import render_still

SIZE = (224, 168)


def _read(path: Path) -> np.ndarray:
    return cv2.imread(str(path))[..., ::-1]


def label(image: np.ndarray, text: str) -> np.ndarray:
    image = np.ascontiguousarray(image.copy())
    cv2.rectangle(image, (0, 0), (image.shape[1], 18), (0, 0, 0), -1)
    cv2.putText(image, text, (4, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (255, 255, 255), 1, cv2.LINE_AA)
    return image


def task_pictures(task: str) -> dict[str, Callable[[int, tuple[int, int]], np.ndarray]]:
    """The pictures a task draws itself, by axis: ``PICTURES`` of the ``perturb_pictures`` module
    beside its axes' module, each ``fn(seed, size) -> image``."""
    from sim.tasks import get_task

    target = get_task(task).perturbations
    if not target:
        return {}
    package = target.split(":")[0].rsplit(".", 1)[0]
    try:
        module = importlib.import_module(f"{package}.perturb_pictures")
    except ModuleNotFoundError:
        return {}
    return getattr(module, "PICTURES", {})


def draw(out: str | Path, seed: int = 3) -> list[Path]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    from sim.tasks import tasks

    for task in sorted(name for name in tasks() if task_axes(name)):
        levels = [label(_read(render_still(task, out / f".{task}_{k}.png", width=SIZE[0], height=SIZE[1], seed=seed,
                                            perturb=parse_spec(task, f"all={k}"))), f"{task} all={k}")
                  for k in range(4)]
        written.append(write_png(np.concatenate(levels, axis=1), out / f"{task}_levels.png"))
        for k in range(4):
            (out / f".{task}_{k}.png").unlink()
        pictures = task_pictures(task)
        for axis in task_axes(task):
            if axis.name not in pictures and axis.modality in ("physics", "behaviour"):
                continue  # timing and dynamics: their values are in each meta.json, no one picture shows them
            name = f"{axis.name}=3"
            if axis.name in pictures:
                image = pictures[axis.name](seed, SIZE)
            else:
                path = render_still(task, out / f"{task}_{axis.name}.png", width=SIZE[0], height=SIZE[1], seed=seed,
                                    perturb=parse_spec(task, name))
                image = _read(path)
            written.append(write_png(label(image, f"{task} {name}"), out / f"{task}_{axis.name}.png"))
    return written


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/perturb"))
    parser.add_argument("--seed", type=int, default=3)
    args = parser.parse_args()
    for path in draw(args.out, args.seed):
        print(path)


if __name__ == "__main__":
    main()
