"""The live perception's flow cache: overlapping windows reuse the flows of the frame pairs they
share, and the flows are the same, byte for byte, as without it."""

from __future__ import annotations

import numpy as np

from learning.perception.features import FlowCache, window_flow


def _moving_frames(count: int) -> np.ndarray:
    """A textured square drifting right a pixel a frame over a noisy background (Farneback needs texture)."""
    rng = np.random.default_rng(3)
    background = rng.integers(0, 255, (120, 160, 3), dtype=np.uint8)
    texture = rng.integers(0, 255, (30, 30, 3), dtype=np.uint8)
    frames = np.repeat(background[None], count, axis=0)
    for k in range(count):
        frames[k, 40:70, 20 + k:50 + k] = texture
    return frames


def test_overlapping_windows_get_the_same_flows_and_compute_each_pair_once():
    frames = _moving_frames(48)
    cache = FlowCache()
    for first in range(0, 48 - 20 + 1, 7):  # the live windows: 20 frames, a stride of 7
        window = frames[first:first + 20]
        assert np.array_equal(window_flow(window, 64, cache), window_flow(window, 64))
    # 5 windows of 19 pairs each cover the 47 pairs of frames 0..47: each computed once, the rest reused.
    assert cache.misses == 47 and cache.hits == 5 * 19 - 47
    flow = window_flow(frames[:20], 64)
    assert flow.shape == (19, 2, 64, 64) and np.abs(flow[:, 0]).max() > 0.5  # the square's motion is seen


def test_the_cache_keeps_only_its_newest_pairs():
    frames = _moving_frames(12)
    cache = FlowCache(pairs=4)
    window_flow(frames, 64, cache)  # 11 pairs: the last 4 are kept
    window_flow(frames[7:], 64, cache)
    assert cache.misses == 11 and cache.hits == 4
    window_flow(frames[:3], 64, cache)  # long gone: computed again
    assert cache.misses == 13
