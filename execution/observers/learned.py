"""The learned observer: TR-LfD's window classifiers on the camera's frames and the microphone's sound.

It is a :class:`learning.perception.observer.Observer`: it receives a window's frames, sound and
times and nothing of the simulator's ground truth. Its model is the ``perception/`` folder that
``tlfd train --perception srl`` writes into a model folder (``--observer-model`` names another).
"""

from __future__ import annotations

from pathlib import Path

from formats.errors import UserError
from learning.perception.modeling_srl import LearnedObserver, SrlPerception
from execution.observers import ObserverOptions

_LOADED: dict[str, SrlPerception] = {}


def make_learned(options: ObserverOptions) -> LearnedObserver:
    if options.model is None:
        raise UserError("--observer learned needs a model with perception (train with --perception srl)")
    folder = Path(options.model)
    folder = folder / "perception" if (folder / "perception").is_dir() else folder
    key = str(folder.resolve())
    if key not in _LOADED:  # one copy of the networks per process serves every episode
        _LOADED[key] = SrlPerception.load(folder)
    return LearnedObserver(_LOADED[key])
