"""sim.depth.DepthWriter: a streamed depth.npz reads back as np.stack of its frames, in bounded memory."""

import tracemalloc
import zipfile

import numpy as np
import pytest

from sim.depth import DepthWriter


def _frames(count, height, width, seed=0):
    rng = np.random.default_rng(seed)
    return [rng.integers(0, 65536, size=(height, width), dtype=np.uint16) for _ in range(count)]


@pytest.mark.parametrize("count,height,width", [(1, 1, 1), (3, 48, 64), (17, 31, 7), (40, 224, 224)])
def test_streamed_file_loads_as_the_stacked_frames(tmp_path, count, height, width):
    frames = _frames(count, height, width)
    path = tmp_path / "depth.npz"
    with DepthWriter(path, width, height) as writer:
        for frame in frames:
            writer.write(frame)
    assert writer.frames == count
    with np.load(path) as data:
        assert data.files == ["depth_mm"]
        depth = data["depth_mm"]
    want = np.stack(frames)
    assert depth.dtype == np.uint16 and depth.shape == (count, height, width)
    np.testing.assert_array_equal(depth, want)
    # The same contents as numpy's own writer gives, in the same kind of file.
    reference = tmp_path / "reference.npz"
    np.savez_compressed(reference, depth_mm=want)
    with np.load(reference) as data:
        np.testing.assert_array_equal(depth, data["depth_mm"])
    with zipfile.ZipFile(path) as archive:
        (info,) = archive.infolist()
        assert info.filename == "depth_mm.npy" and info.compress_type == zipfile.ZIP_DEFLATED
        assert archive.testzip() is None
    assert sorted(p.name for p in tmp_path.iterdir()) == ["depth.npz", "reference.npz"], "no temporary file left"


def test_zero_frames_give_an_empty_array_of_the_frame_size(tmp_path):
    # np.stack([]) raises; the writer gives the (0, H, W) array instead.
    path = tmp_path / "depth.npz"
    DepthWriter(path, 5, 3).close()
    with np.load(path) as data:
        depth = data["depth_mm"]
    assert depth.shape == (0, 3, 5) and depth.dtype == np.uint16


def test_frames_are_checked(tmp_path):
    with DepthWriter(tmp_path / "depth.npz", 4, 3) as writer:
        with pytest.raises(ValueError, match="shape"):
            writer.write(np.zeros((4, 3), np.uint16))  # width and height swapped
        with pytest.raises(TypeError, match="uint16"):
            writer.write(np.zeros((3, 4), np.float32))
        writer.write(np.zeros((3, 4), np.uint16)[:, ::-1])  # not contiguous: fine
    with np.load(tmp_path / "depth.npz") as data:
        assert data["depth_mm"].shape == (1, 3, 4)


def test_an_exception_leaves_no_file(tmp_path):
    path = tmp_path / "depth.npz"
    with pytest.raises(RuntimeError):
        with DepthWriter(path, 8, 8) as writer:
            writer.write(np.ones((8, 8), np.uint16))
            raise RuntimeError("the episode failed")
    assert not list(tmp_path.iterdir()), "neither depth.npz nor a temporary file"


def test_memory_stays_bounded(tmp_path):
    count, height, width = 200, 224, 224
    array_bytes = count * height * width * 2  # about 20 MB
    base = np.arange(height * width, dtype=np.uint16).reshape(height, width)
    tracemalloc.start()
    try:
        with DepthWriter(tmp_path / "depth.npz", width, height) as writer:
            for k in range(count):
                writer.write(base + np.uint16(k))
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < array_bytes / 10, f"peak {peak} bytes while writing {array_bytes} bytes of frames"
    with np.load(tmp_path / "depth.npz") as data:
        np.testing.assert_array_equal(data["depth_mm"], np.stack([base + np.uint16(k) for k in range(count)]))
