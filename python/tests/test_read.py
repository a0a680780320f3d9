# Container.read against `tamr extract`, and slicing against read.

import numpy as np
import pytest

import tamr
from conftest import CONTAINER_OPTIONS

KINDS = list(CONTAINER_OPTIONS)

# (level, rank, box) with box x0, y0, z0, x1, y1, z1 as --box; None: the whole level.
REQUESTS = [
    (0, None, None),
    (0, 3, (5, 2, 1, 33, 31, 29)),
    (0, None, (11, 11, 11, 13, 14, 17)),  # across brick borders (12 inner voxels)
    (1, 6, None),
    (1, None, (0, 3, 2, 20, 18, 9)),
    (2, 2, (1, 0, 0, 10, 9, 8)),
]


def extract(tamr_cli, tmp_path, path, level, rank, box, type_name=None):
    out = tmp_path / "out.raw"
    args = ["extract", path, "-o", out, "--level", level]
    if rank is not None:
        args += ["--rank", rank]
    if box is not None:
        args += ["--box", ",".join(map(str, box))]
    if type_name is not None:
        args += ["--type", type_name]
    tamr_cli(*args)
    return out


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("level, rank, box", REQUESTS)
def test_read_equals_tamr_extract(tmp_path, tamr_cli, containers, kind, level, rank, box):
    c = tamr.open(containers[kind])
    ours = c.read(level=level, rank=rank, box=box)
    x0, y0, z0, x1, y1, z1 = box or (0, 0, 0) + c.shape(level)[::-1]
    assert ours.shape == (z1 - z0, y1 - y0, x1 - x0) and ours.dtype == c.dtype
    theirs = np.fromfile(extract(tamr_cli, tmp_path, containers[kind], level, rank, box), dtype=c.dtype)
    assert np.array_equal(ours, theirs.reshape(ours.shape))
    floats = c.read(level=level, rank=rank, box=box, dtype=np.float32)
    theirs = np.fromfile(extract(tamr_cli, tmp_path, containers[kind], level, rank, box, "f32"), dtype=np.float32)
    assert floats.dtype == np.float32 and np.array_equal(floats, theirs.reshape(ours.shape))


@pytest.mark.parametrize("dtype, type_name", [(np.uint8, "u8"), (np.int32, "i32"), (np.float64, "f64")])
def test_read_as_another_type_equals_tamr_extract_type(tmp_path, tamr_cli, containers, dtype, type_name):
    c = tamr.open(containers["bricked"])
    box = (3, 4, 5, 30, 20, 25)
    ours = c.read(box=box, rank=4, dtype=dtype)
    theirs = np.fromfile(extract(tamr_cli, tmp_path, containers["bricked"], 0, 4, box, type_name), dtype=dtype)
    assert ours.dtype == np.dtype(dtype) and np.array_equal(ours, theirs.reshape(ours.shape))


def test_ranks_and_levels_change_what_is_read(containers, volume):
    c = tamr.open(containers["bricked"])
    full, truncated = c.read(), c.read(rank=2)
    error = lambda a: np.abs(a.astype(np.float64) - volume).mean()
    assert error(truncated) > 10 * error(full)
    assert c.read(rank=c.rank).tobytes() == full.tobytes()
    assert c.read(level=1).shape == c.shape(1) == (15, 18, 20)


@pytest.mark.parametrize("kind", KINDS)
def test_slices_equal_reads_of_their_boxes(containers, kind):
    c = tamr.open(containers[kind])
    for level in range(c.levels):
        z, y, x = c.shape(level)
        assert np.array_equal(c[level][1:z - 1, 2:, :x // 2], c.read(level, box=(0, 2, 1, x // 2, y, z - 1)))
        assert np.array_equal(c[level][...], c.read(level))
        assert np.array_equal(np.asarray(c[level]), c.read(level))
    level = c[0]
    assert np.array_equal(level[-5:, :-3, -7:-1], c.read(box=(33, 0, 25, 39, 33, 30)))
    assert np.array_equal(level[:, 4:100], c.read(box=(0, 4, 0, 40, 36, 30)))  # clipped as numpy
    assert np.array_equal(level[..., 3], c.read(box=(3, 0, 0, 4, 36, 30))[:, :, 0])
    assert np.array_equal(level[7, 1:3], c.read(box=(0, 1, 7, 40, 3, 8))[0])
    assert np.array_equal(level[-1, ..., -2], c.read(box=(38, 0, 29, 39, 36, 30))[0, :, 0])
    assert level[2, 3, 4] == c.read(box=(4, 3, 2, 5, 4, 3))[0, 0, 0]
    assert level[2, 3, 4].dtype == c.dtype and np.ndim(level[2, 3, 4]) == 0
    assert level[5:5].shape == (0, 36, 40) and level[5:5].dtype == c.dtype
    assert level[np.int64(3), :, np.int32(0):np.int32(2)].shape == (36, 2)
    assert c[-1].level == c.levels - 1 and len(c) == c.levels and len(level) == 30


@pytest.mark.parametrize("kind", KINDS)
def test_at_rank_equals_read_at_that_rank(containers, kind):
    c = tamr.open(containers[kind])
    for rank in (2, 5, c.rank):
        view = c.at_rank(rank)
        for level in range(c.levels):
            assert np.array_equal(view[level][...], c.read(level, rank=rank))
            assert np.array_equal(view[level][2:, 1:4], c.read(level, rank=rank)[2:, 1:4])
        assert np.array_equal(view.read(1, box=(1, 2, 3, 4, 5, 6)), c.read(1, rank=rank, box=(1, 2, 3, 4, 5, 6)))


def test_slices_refuse_what_numpy_would_not_give_as_a_box(containers):
    level = tamr.open(containers["bricked"])[0]
    with pytest.raises(ValueError, match="step"):
        level[::2]
    with pytest.raises(ValueError, match="step"):
        level[:, 3:1:-1]
    with pytest.raises(IndexError):
        level[30]
    with pytest.raises(IndexError):
        level[0, -37]
    with pytest.raises(IndexError):
        level[0, 0, 0, 0]
    with pytest.raises(IndexError):
        level[..., 0, ...]
    with pytest.raises(IndexError):
        level[None]
    with pytest.raises(IndexError):
        level[[1, 2]]
    with pytest.raises(IndexError):
        tamr.open(containers["bricked"])[3]


def test_container_describes_itself(containers, volume):
    c = tamr.open(containers["global"])
    info = c.info()
    assert info["format"] == "tamr" and info["model"] == c.model == "global"
    assert info["dims"] == list(volume.shape[::-1]) and info["rank"] == c.rank == 12
    assert info["lod_ranks"] == c.ranks == [4, 8, 12] and len(info["levels"]) == c.levels == 3
    assert c.dtype == np.int16 and c.value_range == (volume.min(), volume.max())
    assert c.file_bytes == info["bytes"] and c.path == containers["global"]
    assert "bricks" in c.info(bricks=True) and "bricks" not in info
    b = tamr.open(containers["bricked"])
    assert b.model == "bricked" and b.ranks == [] and b.rank == 10 and b.lod_errors(0) == []
    assert "bricked" in repr(b) and "40x36x30" in repr(b)
