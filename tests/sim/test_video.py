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


def _fill_freed_heap(byte):
    """Leave the calling thread's malloc arena full of ``byte``: blocks written, then freed."""
    import ctypes

    libc = ctypes.CDLL(None)
    libc.malloc.restype = ctypes.c_void_p
    blocks = [libc.malloc(size) for size in (64, 256, 1024, 4096, 16384, 65536, 100000) * 50]
    for block, size in zip(blocks, (64, 256, 1024, 4096, 16384, 65536, 100000) * 50):
        ctypes.memset(block, byte, size)
    for block in blocks:
        libc.free(ctypes.c_void_p(block))


def test_the_same_frames_give_the_same_bytes_whatever_the_heap_held(tmp_path):
    """x264's MB-tree read memory it never wrote: a heap full of 0xff changed the file (and its
    decoded frames), so a dataset depended on what its process had done before."""
    from sim.video import _encoder_thread

    frames = _frames(n=40)
    clean = write_video(tmp_path / "clean.mp4", frames, fps=10).read_bytes()
    for byte in (0xFF, 0x00, 0xFF):
        _encoder_thread().submit(_fill_freed_heap, byte).result()
        _fill_freed_heap(byte)
        assert write_video(tmp_path / "dirty.mp4", frames, fps=10).read_bytes() == clean, hex(byte)
