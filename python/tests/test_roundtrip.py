# numpy -> container -> numpy for every sample type and memory order, and volume files.

import numpy as np
import pytest

import tamr
from conftest import DTYPES, SHAPE, smooth_volume

PSNR = 70  # the rate–distortion mode lands level 0 in [PSNR, PSNR + 1] dB


def psnr(a, b):
    span = float(b.max()) - float(b.min())
    rmse = np.sqrt(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return 20 * np.log10(span / rmse)


@pytest.mark.parametrize("dtype", DTYPES, ids=lambda t: np.dtype(t).name)
def test_round_trip_meets_the_target_in_both_memory_orders(tmp_path, dtype):
    v = smooth_volume(dtype)
    reads = {}
    for order in "CF":
        source = np.asarray(v, order=order)
        assert source.flags[f"{order}_CONTIGUOUS"] and not (order == "F" and source.flags.c_contiguous)
        path = tmp_path / f"{order}.tamr"
        # Plain files only: an 8-bit volume's lossless file is smaller than its 70 dB one (below).
        report = tamr.compress(source, path, psnr=PSNR, try_error_bounded=False)
        assert all(t["max_error"] is None for t in report["trials"])
        c = tamr.open(path)
        out = c.read()
        assert out.shape == SHAPE and out.dtype == np.dtype(dtype) and out.flags.c_contiguous
        assert c.shape() == SHAPE and c.dtype == np.dtype(dtype)
        # Level 0 as read is what the report measured, inside the target's window.
        measured = psnr(out, v)
        assert PSNR <= measured <= PSNR + 1
        assert measured == pytest.approx(report["level0_psnr"], abs=0.01)
        # No brick given: the brick probe built trial 1 at the other edges too.
        probes = report["brick_probes"]
        assert len(probes) == 2 and len({p["brick"] for p in probes}) == 2
        assert all(p["brick"] in (32, 44, 64) and p["bits_per_voxel"] > 0 and p["psnr"] > 0 for p in probes)
        # Measured largest errors: one step of an 8-bit type, else up to 3.6e-3 of the span, on
        # the volume's faces: a face sample counts once in its brick's decomposition, not once
        # per clamped copy (docs/decisions.md, "Edge bricks"; 1.67e-3 before).
        span = float(v.max()) - float(v.min())
        assert np.abs(out.astype(np.float64) - v).max() <= max(4e-3 * span, 1.0)
        reads[order] = out
    assert np.array_equal(reads["C"], reads["F"])


def test_a_target_searched_on_a_sample_of_the_slabs_is_met(tmp_path):
    v = (np.random.default_rng(3).normal(size=(256, 24, 20)).cumsum(axis=0) * 4 + 100).astype(np.float32)
    report = tamr.compress(v, tmp_path / "s.tamr", psnr=45, trial_sample=2)
    assert report["sample_stride"] == 2 and len(report["sample_trials"]) >= 3
    assert all(t["bits_per_voxel"] > 0 for t in report["sample_trials"])
    assert report["brick_probes"] == []
    assert 45 <= psnr(tamr.open(tmp_path / "s.tamr").read(), v) <= 46


def test_rate_distortion_optimized_codes_trade_error_for_bytes(tmp_path):
    # At one step, rdo moves core codes toward zero where the bits saved outweigh the error: a
    # smaller file at about the same error (measured here: 0.27 dB better, as the mode slices it
    # leaves empty go with their factor columns' rounding noise).
    v = smooth_volume(np.float32)
    step = 1e-3 * (float(v.max()) - float(v.min()))
    rounded = tamr.compress(v, tmp_path / "r.tamr", step=step, rdo=0)
    optimized = tamr.compress(v, tmp_path / "o.tamr", step=step)
    assert optimized["file_bytes"] < rounded["file_bytes"]
    assert abs(optimized["level0_psnr"] - rounded["level0_psnr"]) < 1.0


@pytest.mark.parametrize("dtype", [np.uint8, np.int16, np.float32], ids=lambda t: np.dtype(t).name)
@pytest.mark.parametrize("model", ["bricked", "global"])
def test_the_error_bounded_mode_holds_its_bound(tmp_path, dtype, model):
    # max_error: every voxel read at full rank within the bound; 0 is lossless for integers.
    v = smooth_volume(dtype)
    span = float(v.max()) - float(v.min())
    bounds = [0, 2] if np.dtype(dtype).kind in "iu" else [1e-3 * span]
    for bound in bounds:
        report = tamr.compress(v, tmp_path / "b.tamr", model=model, max_error=bound)
        out = tamr.open(tmp_path / "b.tamr").read()
        error = np.abs(out.astype(np.float64) - v.astype(np.float64)).max()
        assert error <= bound, (bound, error)
        assert report["trials"][report["kept"]]["bits_per_voxel"] == min(t["bits_per_voxel"] for t in report["trials"])
    with pytest.raises(tamr.InvalidArgument):
        tamr.compress(v, tmp_path / "b.tamr", model=model, max_error=1.0, psnr=40)


@pytest.mark.parametrize("dtype", [np.uint8, np.float32], ids=lambda t: np.dtype(t).name)
def test_an_error_target_keeps_an_error_bounded_file_where_it_is_smaller(tmp_path, dtype):
    # 70 dB of an 8-bit range is an RMSE of 0.08: the lossless file (max error 0) is within it
    # and smaller than the plain search's; float volumes try no bounded file.
    v = smooth_volume(dtype)
    plain = tamr.compress(v, tmp_path / "p.tamr", psnr=PSNR, try_error_bounded=False)
    report = tamr.compress(v, tmp_path / "b.tamr", psnr=PSNR)
    out = tamr.open(tmp_path / "b.tamr").read()
    if dtype == np.uint8:
        assert report["max_error"] == 0.0
        assert np.array_equal(out, v)
        assert report["file_bytes"] < plain["file_bytes"]
        assert sum(t["max_error"] is not None for t in report["trials"]) >= 1
    else:
        assert report["max_error"] is None and all(t["max_error"] is None for t in report["trials"])
        assert report["file_bytes"] == plain["file_bytes"]
        assert PSNR <= psnr(out, v) <= PSNR + 1
    with pytest.raises(tamr.InvalidArgument):
        tamr.compress(v, tmp_path / "x.tamr", rank=8, try_error_bounded=False)  # no target


@pytest.mark.parametrize("dtype", [np.uint8, np.float32, np.float64], ids=lambda t: np.dtype(t).name)
def test_fixed_rank_round_trip_error_is_small(tmp_path, dtype):
    v = smooth_volume(dtype)
    report = tamr.compress(v, tmp_path / "v.tamr", rank=16)
    out = tamr.open(tmp_path / "v.tamr").read()
    span = float(v.max()) - float(v.min())
    # Measured at rank 16 with the default quantization: max 4.23e-3 of the span (u8: 2 steps).
    assert np.abs(out.astype(np.float64) - v).max() <= max(5e-3 * span, 2.0)
    assert report["level0_psnr"] is None and report["file_bytes"] == (tmp_path / "v.tamr").stat().st_size
    assert report["bits_per_voxel"] == pytest.approx(8 * report["file_bytes"] / v.size)


def test_strided_views_compress_as_their_copies(tmp_path, volume):
    views = {
        "reversed": volume[::-1, :, ::-1],
        "every_other_row": volume[:, ::2, :],
        "transposed": np.ascontiguousarray(volume.transpose(2, 1, 0)).transpose(2, 1, 0),
    }
    for name, view in views.items():
        assert not view.flags.c_contiguous or name == "transposed"
        tamr.compress(view, tmp_path / f"{name}.tamr", rank=8)
        tamr.compress(np.ascontiguousarray(view), tmp_path / f"{name}_copy.tamr", rank=8)
        a = tamr.open(tmp_path / f"{name}.tamr").read()
        b = tamr.open(tmp_path / f"{name}_copy.tamr").read()
        assert a.shape == view.shape and np.array_equal(a, b), name


def test_spacing_is_numpy_order(tmp_path, volume):
    tamr.compress(volume, tmp_path / "s.tamr", rank=8, spacing=(3.0, 2.0, 0.5))
    c = tamr.open(tmp_path / "s.tamr")
    assert c.spacing(0) == (3.0, 2.0, 0.5) and c.spacing(1) == (6.0, 4.0, 1.0)
    assert c.info()["spacing"] == [0.5, 2.0, 3.0]  # the CLI's x, y, z


def test_global_model_reports_lod_errors(tmp_path, volume):
    # Seeded noise makes the field full rank: truncation shows in the errors.
    noisy = volume + np.random.default_rng(7).integers(-2000, 2000, volume.shape, dtype=np.int16)
    report = tamr.compress(noisy, tmp_path / "g.tamr", model="global", brick=16, rank=12, lod_ranks="4,8,12")
    c = tamr.open(tmp_path / "g.tamr")
    assert c.model == "global" and report["model"] == "global" and c.rank == 12 and c.ranks == [4, 8, 12]
    for level in range(c.levels):
        errors = c.lod_errors(level)
        assert [e["rank"] for e in errors] == c.ranks
        assert set(errors[0]) == {"rank", "mean", "std", "max"}
        info_errors = c.info()["levels"][level]["lod_errors"]
        assert [e["mean"] for e in info_errors] == pytest.approx([e["mean"] for e in errors])
    level0 = [e["mean"] for e in c.lod_errors(0)]
    assert level0[0] > level0[1] > level0[2] > 0


def test_a_path_source_compresses_as_its_array(tmp_path, volume):
    tamr.write_volume(tmp_path / "v.nrrd", volume)
    tamr.compress(tmp_path / "v.nrrd", tmp_path / "file.tamr", rank=8)
    tamr.compress(volume, tmp_path / "array.tamr", rank=8)
    assert np.array_equal(tamr.open(tmp_path / "file.tamr").read(), tamr.open(tmp_path / "array.tamr").read())
    # A raw file needs its dims (x, y, z, as --dims) and type.
    volume.tofile(tmp_path / "v.raw")
    tamr.compress(str(tmp_path / "v.raw"), tmp_path / "raw.tamr", rank=8, dims=SHAPE[::-1], dtype=np.int16)
    assert np.array_equal(tamr.open(tmp_path / "raw.tamr").read(), tamr.open(tmp_path / "array.tamr").read())


VOLUME_FORMATS = ["raw", "nrrd", "nhdr"] + (["tif"] if tamr.components["tiff"] else [])


@pytest.mark.parametrize("dtype", DTYPES, ids=lambda t: np.dtype(t).name)
@pytest.mark.parametrize("extension", VOLUME_FORMATS)
def test_write_volume_then_read_volume_gives_the_array(tmp_path, dtype, extension):
    # Samples pass through float32: exact for 8- and 16-bit types and float32, within float32
    # precision for the others.
    v = np.asfortranarray(smooth_volume(dtype, shape=(5, 7, 9)))
    path = tmp_path / f"v.{extension}"
    tamr.write_volume(path, v, spacing=(2.0, 1.0, 0.5))
    options = dict(dims=(9, 7, 5), dtype=dtype) if extension == "raw" else {}
    out = tamr.read_volume(path, **options)
    assert out.shape == v.shape and out.dtype == v.dtype and out.flags.c_contiguous
    if np.dtype(dtype).itemsize <= 2 or dtype == np.float32:
        assert np.array_equal(out, v)
    else:
        assert np.allclose(out.astype(np.float64), v, rtol=2 ** -23, atol=0)
    if extension == "raw":
        assert np.array_equal(np.fromfile(path, dtype=dtype).reshape(v.shape), out)
    else:
        info = tamr.volume_info(path)
        assert info["shape"] == v.shape and info["dtype"] == v.dtype
        if extension != "tif":
            assert info["spacing"] == (2.0, 1.0, 0.5)


def test_a_memory_budget_builds_the_same_container_in_tiles(tmp_path):
    # 150 x 130 samples a slice: a budget of one kilobyte makes tiles of one brick column.
    source = "synthetic:procedural:150,130,60"
    tamr.compress(source, tmp_path / "whole.tamr", rank=8)
    tamr.compress(source, tmp_path / "tiled.tamr", rank=8, memory=1024)
    assert (tmp_path / "tiled.tamr").read_bytes() == (tmp_path / "whole.tamr").read_bytes()
    with pytest.raises(ValueError):
        tamr.compress(source, tmp_path / "x.tamr", memory=0)
