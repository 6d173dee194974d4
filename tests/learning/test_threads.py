"""learning.threads: a block's torch thread count, restored after it (the loop's jobs run on one)."""

import pytest


def test_a_block_runs_on_the_threads_asked_and_the_count_comes_back_even_after_an_error():
    import torch

    from learning.threads import torch_threads

    before = torch.get_num_threads()
    with torch_threads(1):
        assert torch.get_num_threads() == 1
    assert torch.get_num_threads() == before
    with pytest.raises(RuntimeError):
        with torch_threads(1):
            raise RuntimeError("a failed decision")
    assert torch.get_num_threads() == before


def test_a_live_window_is_classified_on_one_thread(monkeypatch):
    """SrlPerception.classify runs its networks on one thread, whatever the process's count."""
    import numpy as np
    import torch

    from learning.perception import modeling_srl

    seen = []

    class Perception(modeling_srl.SrlPerception):
        def __init__(self):
            pass

        def probabilities(self, flow, spectrogram, batch=64):
            seen.append(torch.get_num_threads())
            return np.array([[1.0, 0.0, 0.0]]), np.array([[1.0, 0.0, 0.0]])

        def fuse(self, video, audio):
            return np.array([0])

    monkeypatch.setattr(modeling_srl, "window_flow", lambda frames, size, cache: np.zeros((2, 2)))
    monkeypatch.setattr(modeling_srl, "window_spectrogram", lambda audio, n, spec: np.zeros((2, 2)))
    perception = Perception()
    perception.config = type("C", (), {"features": type("F", (), {"size": 8})()})()
    perception.flows = None
    window = type("W", (), {"frames": np.zeros((3, 4, 4, 3), np.uint8), "audio": None})()
    torch.set_num_threads(2)
    perception.classify(window)
    assert seen == [1]
