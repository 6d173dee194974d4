"""MP4 writing through PyAV: round trip, frame count, and atomic files."""

import numpy as np
import pytest

from sim.video import VideoWriter, read_video, write_video


def _frames(n=12, h=48, w=64):
    # Smooth content moving over time, as rendered frames are (noise would not compress).
    yy, xx = np.mgrid[0:h, 0:w]
    colour = np.array([220.0, 140.0, 60.0])
    return [((np.sin((xx + 3 * t) / 6.0 + yy / 9.0) * 0.5 + 0.5)[..., None] * colour).astype(np.uint8)
            for t in range(n)]


def test_video_round_trip_keeps_every_frame_and_its_content(tmp_path):
    frames = _frames()
    path = write_video(tmp_path / "clip.mp4", frames, fps=10)
    back = read_video(path)
    assert back.shape == (len(frames), 48, 64, 3)
    assert np.abs(back.astype(int) - np.stack(frames).astype(int)).mean() < 4.0


def test_an_interrupted_video_leaves_no_file(tmp_path):
    with pytest.raises(RuntimeError):
        with VideoWriter(tmp_path / "clip.mp4", 10, 64, 48) as writer:
            writer.write(_frames(1)[0])
            raise RuntimeError("killed")
    assert list(tmp_path.iterdir()) == []
