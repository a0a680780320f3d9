# Bad arguments and bad files raise Python exceptions of the documented kinds, never crash.

import shutil
import struct

import numpy as np
import pytest

import tamr


def test_exception_hierarchy():
    assert issubclass(tamr.Error, Exception)
    assert issubclass(tamr.InvalidArgument, tamr.Error) and issubclass(tamr.InvalidArgument, ValueError)
    assert issubclass(tamr.FormatError, tamr.Error) and not issubclass(tamr.FormatError, ValueError)
    assert issubclass(tamr.IoError, tamr.Error) and issubclass(tamr.IoError, OSError)
    assert issubclass(tamr.MissingFileError, tamr.IoError) and issubclass(tamr.MissingFileError, FileNotFoundError)
    assert issubclass(tamr.NumericalError, tamr.Error) and issubclass(tamr.NumericalError, ArithmeticError)
    assert issubclass(tamr.Unsupported, tamr.Error)


def test_missing_and_foreign_files(tmp_path, volume):
    with pytest.raises(FileNotFoundError, match="missing.tamr") as e:
        tamr.open(tmp_path / "missing.tamr")
    assert isinstance(e.value, tamr.Error) and e.value.errno == 2
    with pytest.raises(FileNotFoundError):
        tamr.compress(str(tmp_path / "missing.nrrd"), tmp_path / "out.tamr")
    with pytest.raises(FileNotFoundError):
        tamr.read_volume(tmp_path / "missing.nrrd")
    tamr.write_volume(tmp_path / "v.nrrd", volume)
    with pytest.raises(tamr.FormatError, match="not a tamr container"):
        tamr.open(tmp_path / "v.nrrd")
    (tmp_path / "empty.tamr").write_bytes(b"")
    with pytest.raises(tamr.FormatError):
        tamr.open(tmp_path / "empty.tamr")
    with pytest.raises(ValueError):  # a raw file without dims and type
        tamr.read_volume(_raw(tmp_path, volume))
    with pytest.raises(tamr.FormatError):  # a raw file whose size does not match
        tamr.read_volume(_raw(tmp_path, volume), dims=(40, 36, 31), dtype=np.int16)


def _raw(tmp_path, volume):
    path = tmp_path / "v.raw"
    volume.tofile(path)
    return path


def test_bad_read_arguments(containers):
    c = tamr.open(containers["bricked"])
    for call in (lambda: c.read(level=3), lambda: c.read(level=-1), lambda: c.shape(3),
                 lambda: c.read(rank=11), lambda: c.read(rank=0), lambda: c.at_rank(11), lambda: c.lod_errors(9),
                 lambda: c.read(box=(0, 0, 0, 41, 36, 30)), lambda: c.read(box=(5, 0, 0, 5, 36, 30)),
                 lambda: c.read(box=(0, 0, 0, 1, 1)), lambda: c.read(box=(-1, 0, 0, 1, 1, 1)),
                 lambda: c.read(level=1, box=(0, 0, 0, 21, 1, 1))):
        with pytest.raises(ValueError):
            call()
    for call in (lambda: c.read(dtype=np.int64), lambda: c.read(dtype=object), lambda: c.read(dtype="u8"),
                 lambda: c.read(level=1.0), lambda: c.read(box=(0.5, 0, 0, 1, 1, 1)), lambda: c.read(box=3),
                 lambda: c[1.5]):
        with pytest.raises(TypeError):
            call()
    with pytest.raises(ValueError, match="byte order"):
        c.read(dtype=">i2")


def test_bad_compress_arguments(tmp_path, volume):
    out = tmp_path / "out.tamr"
    value_errors = [
        (volume[0], {}),                                # 2-D
        (volume[None], {}),                             # 4-D
        (volume.astype(">i2"), {}),                     # not native byte order
        (volume[:0], {}),                               # no voxels
        (np.lib.stride_tricks.as_strided(volume, strides=(0, 80, 2)), {}),  # voxels share memory
        (volume, {"model": "tucker"}), (volume, {"rank": 0}), (volume, {"brick": 4}),
        (volume, {"psnr": float("nan")}), (volume, {"psnr": 40, "rmse": 3}), (volume, {"psnr": 40, "rank": 8}),
        (volume, {"block_order": "sorted"}), (volume, {"init": "zero"}), (volume, {"threads": 0}),
        (volume, {"max_trials": 21}), (volume, {"lod_ranks": [4]}),  # LOD ranks are model 2's
        (volume, {"psnr": 40, "trial_sample": 65}), (volume, {"trial_sample": 2}),  # a target's only
        (volume, {"step": 1, "rdo": -1}), (volume, {"rdo": 0}),  # rdo tunes the rate–distortion mode only
        (volume, {"quant": "X:9"}), (volume, {"spacing": (1, 0, 1)}), (volume, {"spacing": (1, 1)}),
        (volume, {"dims": (40, 36, 30)}), (volume, {"nonfinite": "ignore"}),
    ]
    for source, options in value_errors:
        with pytest.raises(ValueError):
            tamr.compress(source, out, **options)
    type_errors = [
        (volume, {"unknown_option": 1}), (volume.astype(object), {}), (volume.astype(np.int64), {}),
        (volume.astype(bool), {}), (volume.astype(np.float16), {}), (volume.tolist(), {}), (42, {}),
        (volume, {"rank": 8.5}), (volume, {"psnr": "40"}), (volume, {"progress": 3}),
    ]
    for source, options in type_errors:
        with pytest.raises(TypeError):
            tamr.compress(source, out, **options)
    with pytest.raises(TypeError):
        tamr.compress(volume)  # no output
    tamr.write_volume(tmp_path / "v.nrrd", volume)
    with pytest.raises(ValueError, match="is the input"):
        tamr.compress(tmp_path / "v.nrrd", tmp_path / "v.nrrd")
    (tmp_path / "v.nrrd").unlink()
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_nonfinite_policies_are_applied(tmp_path, volume):
    v = volume.astype(np.float32)
    v[3, 4, 5] = np.nan
    with pytest.raises(tamr.FormatError, match="NaN"):  # nonfinite="error"
        tamr.compress(v, tmp_path / "nan.tamr", rank=8)
    tamr.compress(v, tmp_path / "nan.tamr", rank=8, nonfinite="zero")
    assert np.isfinite(tamr.open(tmp_path / "nan.tamr").read()).all()


def test_bad_volume_files(tmp_path, volume):
    with pytest.raises(ValueError, match="png"):
        tamr.write_volume(tmp_path / "v.png", volume)
    with pytest.raises(ValueError):
        tamr.write_volume(tmp_path / "v.nrrd", volume[0])
    with pytest.raises(TypeError):
        tamr.write_volume(tmp_path / "v.nrrd", volume.astype(np.complex64))
    with pytest.raises(FileNotFoundError):
        tamr.write_volume(tmp_path / "no" / "such" / "dir.nrrd", volume)
    assert list(tmp_path.iterdir()) == []  # nothing left behind


def _index_offset(data):
    # docs/format.md, "Header": the index offset is the u64 at byte 148.
    return struct.unpack_from("<Q", data, 148)[0]


@pytest.mark.parametrize("kind", ["bricked", "global", "coded"])
@pytest.mark.parametrize("region", ["header", "payload", "index"])
def test_a_flipped_byte_is_a_format_error(tmp_path, containers, kind, region):
    data = bytearray(open(containers[kind], "rb").read())
    index = _index_offset(data)
    where = {"header": 40, "payload": 512 + (index - 512) // 2, "index": index + 30}[region]
    data[where] ^= 0x5A
    path = tmp_path / "corrupt.tamr"
    path.write_bytes(bytes(data))
    with pytest.raises(tamr.FormatError):
        c = tamr.open(path, cache_bytes=0)
        for level in range(c.levels):
            c.read(level)
    shutil.copy(containers[kind], path)  # the intact copy reads
    tamr.open(path).read()


def test_a_truncated_container_is_a_format_error(tmp_path, containers):
    data = open(containers["bricked"], "rb").read()
    for size in (100, 600, len(data) - 1):
        path = tmp_path / f"cut{size}.tamr"
        path.write_bytes(data[:size])
        with pytest.raises(tamr.FormatError):
            tamr.open(path)
