"""tamr: scalar volumes as multiresolution Tucker models in .tamr containers (docs/python.md).

    import numpy as np, tamr
    report = tamr.compress(volume, "v.tamr", psnr=50)   # volume: a (z, y, x) numpy array
    c = tamr.open("v.tamr")
    part = c[1][0:16, :, 8:40]          # level 1 at the stored rank, sliced as numpy slices
    coarse = c.at_rank(8)[0][...]       # level 0 with every brick truncated to rank 8
    same = c.read(level=1, box=(8, 0, 0, 40, c.shape(1)[1], 16))   # x0, y0, z0, x1, y1, z1

Orders: arrays, shapes and spacings are numpy's, (z, y, x); a `box` and the `dims` of a raw file
are the CLI's, x first (`tamr extract --box`, `--dims`).

Errors: every error is a `tamr.Error`; bad arguments are also `ValueError` (tamr.InvalidArgument)
or `TypeError`, a missing file is also `FileNotFoundError` (tamr.MissingFileError), other refusals
of the system `OSError` (tamr.IoError), a corrupt or foreign file `tamr.FormatError`.

Threads: compress and read release the GIL; one Container may be read from many threads at once.
"""

import math
import operator
import os
import warnings

import numpy as np

from . import _tamr
from ._tamr import (Error, FormatError, InvalidArgument, IoError, MissingFileError, NumericalError,
                    Unsupported)

__all__ = [
    "Container", "Level", "RankView", "open", "compress", "read_volume", "write_volume", "volume_info",
    "Error", "FormatError", "InvalidArgument", "IoError", "MissingFileError", "NumericalError",
    "Unsupported", "__version__", "components",
]

__version__ = _tamr.version
#: The optional components this build has ("tiff", "hdf5", "zfp", "zlib", "png", "gl": bool).
components = dict(_tamr.components)

# tamr's sample types and the numpy dtypes they are (native byte order).
_SAMPLE_TYPES = {
    np.dtype(np.uint8): "u8", np.dtype(np.int8): "i8", np.dtype(np.uint16): "u16",
    np.dtype(np.int16): "i16", np.dtype(np.uint32): "u32", np.dtype(np.int32): "i32",
    np.dtype(np.float32): "f32", np.dtype(np.float64): "f64",
}
_NUMPY_TYPES = {name: dtype for dtype, name in _SAMPLE_TYPES.items()}

_DEFAULT_CACHE_BYTES = 256 << 20


def _kernel_warning():
    # OpenBLAS picks its kernels when it loads (numpy loads it first); tamr's CLI re-executes
    # itself with a better one (docs/decisions.md, "BLAS kernel"), a Python process cannot.
    current, best, fallback = _tamr.blas_kernel()
    if fallback and not os.environ.get("TAMR_KEEP_BLAS_KERNEL"):
        warnings.warn(f"OpenBLAS uses its generic '{current}' kernels on this CPU: start Python with "
                      f"OPENBLAS_CORETYPE={best} for up to 8x faster compression "
                      "(TAMR_KEEP_BLAS_KERNEL=1 silences this)", RuntimeWarning, stacklevel=2)


_kernel_warning()


# ---- Argument checks ------------------------------------------------------------------------

def _sample_type(dtype, what):
    """tamr's name of a numpy dtype of its set; TypeError for other types, ValueError for a
    non-native byte order."""
    if isinstance(dtype, str) and dtype in ("u8", "i8", "u16", "i16", "u32", "i32", "f32", "f64"):
        # numpy reads "u8" and "i8" as 8-byte integers: a CLI spelling is refused, not guessed.
        raise TypeError(f"{what}: {dtype!r} is tamr's CLI spelling; give a numpy dtype "
                        f"(numpy.{_NUMPY_TYPES[dtype].name})")
    try:
        dt = np.dtype(dtype)
    except TypeError as e:
        raise TypeError(f"{what}: {dtype!r} is not a numpy dtype") from e
    if dt in _SAMPLE_TYPES:
        return _SAMPLE_TYPES[dt]
    if dt.byteorder not in ("=", "|") and dt.newbyteorder("=") in _SAMPLE_TYPES:
        raise ValueError(f"{what}: {dt.str} is not in this machine's byte order: convert it with "
                         "array.astype(array.dtype.newbyteorder('='))")
    raise TypeError(f"{what}: {dt} is none of tamr's sample types "
                    "(uint8 int8 uint16 int16 uint32 int32 float32 float64)")


def _integer(value, what, lowest=0, highest=None):
    if isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{what} must be an integer, not {value!r}")
    try:
        v = operator.index(value)
    except TypeError:
        raise TypeError(f"{what} must be an integer, not {type(value).__name__}") from None
    if v < lowest or (highest is not None and v > highest):
        bound = f"[{lowest}, {highest}]" if highest is not None else f">= {lowest}"
        raise InvalidArgument(f"{what} {v} outside {bound}")
    return v


def _real(value, what, lowest=None, highest=None):
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{what} must be a number, not {type(value).__name__}")
    v = float(value)
    if not math.isfinite(v):
        raise InvalidArgument(f"{what} {value!r} is not finite")
    if (lowest is not None and v < lowest) or (highest is not None and v > highest):
        raise InvalidArgument(f"{what} {v} outside [{lowest}, {highest}]")
    return v


def _choice(value, what, choices):
    if value not in choices:
        raise InvalidArgument(f"{what} {value!r} is none of {', '.join(choices)}")
    return value


def _path(value, what):
    if not isinstance(value, (str, bytes, os.PathLike)):
        raise TypeError(f"{what} must be a path (str or os.PathLike), not {type(value).__name__}")
    return os.fsdecode(os.fspath(value))


def _triple(value, what, convert):
    try:
        items = tuple(value)
    except TypeError:
        raise TypeError(f"{what} must be a sequence of 3 values, not {type(value).__name__}") from None
    if len(items) != 3:
        raise InvalidArgument(f"{what} has {len(items)} values, not 3")
    return tuple(convert(v, what) for v in items)


def _spacing(spacing):
    """(sz, sy, sx) in numpy order -> the facade's (sx, sy, sz)."""
    if spacing is None:
        return (1.0, 1.0, 1.0)
    s = _triple(spacing, "spacing", _real)
    if any(v <= 0 for v in s):
        raise InvalidArgument(f"spacing {s} must be > 0")
    return s[::-1]


def _volume_array(array, what):
    """The tamr sample type of a 3-D numpy array (any strides)."""
    if not isinstance(array, np.ndarray):
        raise TypeError(f"{what} must be a numpy array, not {type(array).__name__}")
    name = _sample_type(array.dtype, f"{what} dtype")
    if array.ndim != 3:
        raise InvalidArgument(f"{what} has {array.ndim} dimensions, not 3 (z, y, x)")
    return name


def _open_options(dims, dtype, header_bytes, big_endian, nonfinite):
    o = _tamr.OpenOptions()
    if dims is not None:
        o.dims = _triple(dims, "dims", lambda v, w: _integer(v, w, 1))
    if dtype is not None:
        o.dtype = _sample_type(dtype, "dtype")
    o.header_bytes = _integer(header_bytes, "header_bytes")
    o.big_endian = bool(big_endian)
    o.nonfinite = _choice(nonfinite, "nonfinite", ("error", "zero", "clamp"))
    return o


def _callback(value, what):
    if value is not None and not callable(value):
        raise TypeError(f"{what} must be callable or None, not {type(value).__name__}")
    return value


# ---- Reading containers ---------------------------------------------------------------------

def open(path, cache_bytes=_DEFAULT_CACHE_BYTES):
    """Opens a .tamr container: maps and validates the file (its index and header checksums;
    a brick's payload checksum is verified when the brick is read).

    `cache_bytes` bounds the decoded bricks kept between reads (0: none), default 256 MiB.
    Raises FileNotFoundError (tamr.MissingFileError) for a missing file, tamr.FormatError for a
    file that is not a valid container, OSError (tamr.IoError) when it cannot be read.
    """
    native = _tamr.Container.open(_path(path, "path"), _integer(cache_bytes, "cache_bytes"))
    return Container(native)


class Container:
    """An open .tamr container (from tamr.open). Read regions with read(), or slice levels:
    c[level][z0:z1, y0:y1, x0:x1] at the stored rank, c.at_rank(k)[level][...] truncated to rank
    k. Reads are thread safe and release the GIL."""

    def __init__(self, native):
        self._native = native

    def __repr__(self):
        z, y, x = self.shape()
        return (f"<tamr.Container {self.path!r}: {self.model}, {x}x{y}x{z} {self.dtype}, "
                f"{self.levels} levels, rank {self.rank}>")

    @property
    def path(self):
        """The path it was opened from (str)."""
        return str(self._native.path)

    @property
    def levels(self):
        """Number of levels; level 0 is full resolution, level L has ceil(dims / 2^L) voxels."""
        return self._native.levels

    @property
    def model(self):
        """"bricked" (model 1: a Tucker model per brick) or "global" (model 2: global bases)."""
        return self._native.model

    @property
    def dtype(self):
        """The numpy dtype of the source's samples: what read() and slicing give by default."""
        return _NUMPY_TYPES[self._native.dtype]

    @property
    def value_range(self):
        """(min, max) of the source's samples."""
        return tuple(self._native.value_range)

    @property
    def rank(self):
        """The stored rank per mode (the largest any brick has): the most a read can ask for."""
        return self._native.rank

    @property
    def ranks(self):
        """The LOD ranks: the ranks whose errors every brick records (model 2), the ones
        lod_errors() reports; [] for a bricked container. Any rank 1..rank can be read."""
        return [int(r) for r in self._native.lod_ranks]

    @property
    def file_bytes(self):
        """Size of the file in bytes."""
        return self._native.file_bytes

    def _level(self, level):
        level = _integer(level, "level")
        if level >= self.levels:
            raise InvalidArgument(f"level {level} outside [0, {self.levels - 1}]")
        return level

    def shape(self, level=0):
        """The shape (z, y, x) of a level in voxels. ValueError for a level outside the container."""
        x, y, z = self._native.dims(self._level(level))
        return (z, y, x)

    def spacing(self, level=0):
        """The voxel size (sz, sy, sx) at a level: the source's, times 2^level."""
        x, y, z = self._native.spacing(self._level(level))
        return (z, y, x)

    def lod_errors(self, level):
        """One dict per LOD rank (see .ranks): {"rank", "mean", "std", "max"} of the bricks'
        RMSE against the original over the level's bricks; [] for a bricked container."""
        return self._native.lod_errors(self._level(level))

    def info(self, bricks=False):
        """The dict of `tamr info --json` (with every brick when `bricks`)."""
        import json
        return json.loads(self._native.info_json(bool(bricks)))

    def read(self, level=0, rank=None, box=None, dtype=None):
        """Reads a region of a level as a new C-order array of shape (z, y, x).

        level: 0 (full resolution) .. levels - 1.
        rank:  None for the stored rank, else 1..rank: every brick truncated to it (Sec. 3.5).
        box:   (x0, y0, z0, x1, y1, z1) in level voxels, end exclusive, as `tamr extract --box`;
               None for the whole level.
        dtype: None for the source's sample type, rounded and clamped as `tamr extract` writes
               it; numpy.float32 for the decoded floats; or any other of tamr's sample types.
        Raises ValueError for a level, rank or box outside the container, TypeError for a dtype
        outside tamr's set, tamr.FormatError for a brick whose payload is corrupt.
        """
        level = _integer(level, "level")
        rank = 0 if rank is None else _integer(rank, "rank", 1)
        if box is None:
            box = (0, 0, 0, 0, 0, 0)  # the facade's "whole level"
        else:
            try:
                box = tuple(box)
            except TypeError:
                raise TypeError(f"box must be (x0, y0, z0, x1, y1, z1), not {type(box).__name__}") from None
            if len(box) != 6:
                raise InvalidArgument(f"box {box} must be (x0, y0, z0, x1, y1, z1)")
            box = tuple(_integer(v, "box") for v in box)
            for axis in range(3):
                if box[axis] >= box[axis + 3]:
                    raise InvalidArgument(f"box {box} is empty along axis {'xyz'[axis]}")
        name = self._native.dtype if dtype is None else _sample_type(dtype, "dtype")
        return self._native.read(level, rank, box, name)

    def at_rank(self, rank):
        """The container truncated to `rank` (1..rank): view[level][...] and view.read(...)
        read every brick at that rank, the multiscale view of model 2 (Sec. 6.3)."""
        rank = _integer(rank, "rank", 1)
        if rank > self.rank:
            raise InvalidArgument(f"rank {rank} above the stored rank {self.rank}")
        return RankView(self, rank)

    def __len__(self):
        return self.levels

    def __getitem__(self, level):
        """c[level]: the level at the stored rank, to slice as a numpy array (negative levels
        count from the coarsest)."""
        return _level_view(self, level, None)

    def __iter__(self):
        return (Level(self, level, None) for level in range(self.levels))


class RankView:
    """A container read at one rank (Container.at_rank): view[level][z0:z1, y0:y1, x0:x1]."""

    def __init__(self, container, rank):
        self.container = container
        self.rank = rank

    def __repr__(self):
        return f"<tamr.RankView rank {self.rank} of {self.container!r}>"

    def __len__(self):
        return self.container.levels

    def __getitem__(self, level):
        return _level_view(self.container, level, self.rank)

    def __iter__(self):
        return (Level(self.container, level, self.rank) for level in range(self.container.levels))

    def read(self, level=0, box=None, dtype=None):
        """Container.read at this view's rank."""
        return self.container.read(level, self.rank, box, dtype)


def _level_view(container, level, rank):
    if isinstance(level, (bool, np.bool_)):
        raise TypeError("a level index must be an integer")
    try:
        level = operator.index(level)
    except TypeError:
        raise TypeError(f"a level index must be an integer, not {type(level).__name__}") from None
    levels = container.levels
    if not -levels <= level < levels:
        raise IndexError(f"level {level} out of range for {levels} levels")
    return Level(container, level % levels, rank)


class Level:
    """One level of a container at one rank, sliced like a read-only numpy array of shape
    (z, y, x): level[z0:z1, y0:y1, x0:x1], integers (which drop their axis), `...`, negative and
    omitted bounds as numpy; steps other than 1 raise ValueError. Each slice reads its box and
    returns a new array of the source's dtype; numpy.asarray(level) reads the whole level."""

    ndim = 3

    def __init__(self, container, level, rank):
        self.container = container
        self.level = level
        self.rank = rank  # None: the stored rank
        self.shape = container.shape(level)

    def __repr__(self):
        rank = "stored rank" if self.rank is None else f"rank {self.rank}"
        return f"<tamr.Level {self.level} ({rank}) shape {self.shape} of {self.container.path!r}>"

    @property
    def dtype(self):
        return self.container.dtype

    @property
    def size(self):
        z, y, x = self.shape
        return z * y * x

    def __len__(self):
        return self.shape[0]

    def __array__(self, dtype=None, copy=None):
        out = self.container.read(self.level, self.rank, None, None)
        return out if dtype is None else out.astype(dtype, copy=False)

    def read(self, box=None, dtype=None):
        """Container.read of this level at this rank."""
        return self.container.read(self.level, self.rank, box, dtype)

    def __getitem__(self, key):
        begin, end, dropped = _slice_box(key, self.shape)
        kept_shape = tuple(end[a] - begin[a] for a in range(3) if a not in dropped)
        if any(b >= e for b, e in zip(begin, end)):
            return np.empty(kept_shape, dtype=self.dtype)
        box = (begin[2], begin[1], begin[0], end[2], end[1], end[0])
        out = self.container.read(self.level, self.rank, box, None)
        if not dropped:
            return out
        out = out.reshape(kept_shape)  # only axes of length 1 go: still C order, no copy
        return out[()] if not kept_shape else out


def _slice_box(key, shape):
    """Begin and end per axis (z, y, x) of a numpy basic index, and the axes an integer drops."""
    if not isinstance(key, tuple):
        key = (key,)
    ellipses = sum(1 for k in key if k is Ellipsis)
    if ellipses > 1:
        raise IndexError("an index can only have a single ellipsis ('...')")
    if ellipses:
        i = next(i for i, k in enumerate(key) if k is Ellipsis)
        key = key[:i] + (slice(None),) * (3 - (len(key) - 1)) + key[i + 1:]
    if len(key) > 3:
        raise IndexError(f"too many indices: a level is 3-dimensional, but {len(key)} were indexed")
    key = key + (slice(None),) * (3 - len(key))
    begin, end, dropped = [], [], []
    for axis, (k, n) in enumerate(zip(key, shape)):
        if isinstance(k, slice):
            step = 1 if k.step is None else _integer(k.step, "a slice step", lowest=-(1 << 62))
            if step != 1:
                raise ValueError(f"slice step {step} along axis {axis}: tamr reads boxes, step 1 only "
                                 "(slice the returned array for strides)")
            start, stop, _ = k.indices(n)
            begin.append(start)
            end.append(max(start, stop))
        elif k is None:
            raise IndexError("numpy.newaxis is not supported: add axes to the returned array")
        elif isinstance(k, (bool, np.bool_)):
            raise IndexError("boolean indices are not supported: index the returned array")
        else:
            try:
                i = operator.index(k)
            except TypeError:
                raise IndexError("only integers, slices (`:`) and ellipsis (`...`) are valid indices") from None
            if not -n <= i < n:
                raise IndexError(f"index {i} is out of bounds for axis {axis} with size {n}")
            i %= n
            begin.append(i)
            end.append(i + 1)
            dropped.append(axis)
    return begin, end, dropped


# ---- Compressing ----------------------------------------------------------------------------

def compress(source, path, model="bricked", *, rank=None, brick=None, border=None, lod_ranks=None,
             block_order="weighted", quant=None, zstd=False, threads=None, iterations=None, seed=1,
             init="random", psnr=None, rmse=None, bpv=None, step=None, max_error=None, try_error_bounded=True,
             max_trials=8, trial_sample=0, factor_scale=1.0, deadzone=0.1, level_growth=2.0, rdo=1.0, memory=None, spacing=None,
             nonfinite="error", dims=None, dtype=None, header_bytes=0, big_endian=False, progress=None, message=None):
    """Compresses a volume into the container `path`, as `tamr compress`; returns a report dict.

    source: a 3-D numpy array of shape (z, y, x) of uint8 int8 uint16 int16 uint32 int32
        float32 float64, in any memory order or strided view (read in place, not copied: do not
        change it while compress runs), or the path of any volume tamr reads (.nrrd .nhdr .nii
        .nii.gz .mha .mhd .tif, "stack:...", "file.h5:/dataset", "synthetic:dental:X,Y,Z", raw
        with dims and dtype).
    path: the output; written under a temporary name and renamed when complete.
    model: "bricked" (model 1) or "global" (model 2).
    The options of `tamr compress --help`, None meaning its default: rank (1..4096), brick
        (8..4096), border (global: 0..64), lod_ranks (global: a sequence of ranks, or "8,10,12"),
        block_order ("weighted" or "plain"), quant ("U:16lin B:8log+"), zstd (bool), threads
        (1..1024: tamr's worker pool and BLAS during this call; default all cores), iterations
        (1..50), seed, init ("random" or "hosvd"); the rate–distortion mode: one of psnr (dB),
        rmse (source units), bpv (bits per voxel), step (psnr, rmse and bpv also try the error-bounded
        mode on integer volumes and keep its file where it is smaller or, for bpv, better;
        try_error_bounded=False: plain files only), with max_trials (1..20), trial_sample (0..64:
        a target's trials first on 1 in this many 64-slice slabs; 0 chooses
        from the volume, 1 builds every trial whole), factor_scale
        (0.01..100), deadzone (0..0.49), level_growth (1..16), rdo (0..10: the weight of bits in the
        rate–distortion optimized core codes; 0 rounds only).
    max_error: the error-bounded mode: every level-0 voxel read at full rank within this many
        source units (integer volumes: taken whole, rounded down, 0 lossless; float32: > 0), alone (the
        Tucker step of the smallest file is searched for) or with step; not with psnr, rmse, bpv.
    memory: bytes the slice windows may take (>= 1), None for no bound; a volume whose planes
        need more is built in tiles: the same container for model 1, within round-off of it
        for model 2 (docs/cluster.md).
    spacing: arrays only: the voxel size (sz, sy, sx), default 1.
    nonfinite: "error" (default), "zero" or "clamp": what NaN and infinite samples become.
    dims (x, y, z, as --dims), dtype, header_bytes, big_endian: for a raw file source.
    progress: callable(phase, done, total), called with the GIL from tamr's threads; done grows
        within a phase. An exception it raises stops the compress and is raised from it (the
        output is not written). Ctrl-C also stops it.
    message: callable(text) for the trial results and warnings of the rate–distortion mode;
        default: warnings become RuntimeWarning, the rest is dropped.

    Returns {"path", "model", "shape", "dtype", "levels", "rank", "lod_ranks", "quantization",
    "step", "value_range", "file_bytes", "bits_per_voxel", "seconds", "total_seconds",
    "bricks_per_level", "constant_per_level", "times", "fits", "level0_rmse", "level0_psnr"
    (rate–distortion mode, else None), "max_error" (the kept file's error bound: max_error's,
    or the one a target chose where the error-bounded mode held more in the bits or was
    smaller; else None), "trials" (each {"step", "rmse", "psnr", "bits_per_voxel", "max_error",
    "finer_lambda" (mixed bounds: each brick at max_error or one less by this slope, else
    None)}), "kept",
    "target", "target_met", "brick_probes" (a target and
    no brick: {"brick", "psnr", "bits_per_voxel"} of the probe's build at each edge not kept, at
    trial 1's step; else empty), "sample_stride" and "sample_trials" (each {"step", "rmse",
    "psnr", "bits_per_voxel"} of a build on the sample of 1 in sample_stride slabs; empty where
    the search built whole volumes only)}.
    Raises TypeError for an unknown keyword, a source that is neither an array nor a path, or an
    array dtype outside tamr's set; ValueError (tamr.InvalidArgument) for options out of range or
    in conflict, an array that is not 3-D or not in native byte order, a target not reached.
    """
    o = _tamr.CompressOptions()
    o.model = _choice(model, "model", ("bricked", "global"))
    if rank is not None:
        o.rank = _integer(rank, "rank", 1, 4096)
    if brick is not None:
        o.brick = _integer(brick, "brick", 8, 4096)
    if border is not None:
        o.border = _integer(border, "border", 0, 64)
        o.border_given = True
    if lod_ranks is not None:
        if isinstance(lod_ranks, str):
            lod_ranks = [v for v in lod_ranks.split(",") if v.strip()]
            try:
                lod_ranks = [int(v) for v in lod_ranks]
            except ValueError:
                raise InvalidArgument(f"lod_ranks {lod_ranks!r} must be integers") from None
        o.lod_ranks = [_integer(v, "lod_ranks", 1, 4096) for v in lod_ranks]
    o.weighted_blocks = _choice(block_order, "block_order", ("weighted", "plain")) == "weighted"
    if quant is not None:
        if not isinstance(quant, str):
            raise TypeError(f"quant must be a str such as 'U:16lin B:8log+', not {type(quant).__name__}")
        o.quant = quant
    o.zstd = bool(zstd)
    if threads is not None:
        o.threads = _integer(threads, "threads", 1, 1024)
    if iterations is not None:
        o.iterations = _integer(iterations, "iterations", 1, 50)
    o.seed = _integer(seed, "seed", 0, (1 << 64) - 1)
    o.hosvd_init = _choice(init, "init", ("random", "hosvd")) == "hosvd"
    if psnr is not None:
        o.psnr = _real(psnr, "psnr")
    if rmse is not None:
        o.rmse = _real(rmse, "rmse")
    if bpv is not None:
        o.bits_per_voxel = _real(bpv, "bpv")
    if step is not None:
        o.step = _real(step, "step")
    if max_error is not None:
        o.max_error = _real(max_error, "max_error")
    o.try_error_bounded = bool(try_error_bounded)
    o.max_trials = _integer(max_trials, "max_trials", 1, 20)
    o.trial_sample = _integer(trial_sample, "trial_sample", 0, 64)
    o.factor_scale = _real(factor_scale, "factor_scale", 0.01, 100.0)
    o.deadzone = _real(deadzone, "deadzone", 0.0, 0.49)
    o.level_growth = _real(level_growth, "level_growth", 1.0, 16.0)
    o.rdo = _real(rdo, "rdo", 0.0, 10.0)
    if memory is not None:
        o.memory = _integer(memory, "memory", 1, (1 << 63) - 1)
    _callback(progress, "progress")
    message = _callback(message, "message") or _default_message
    output = _path(path, "path")

    if isinstance(source, np.ndarray):
        if dims is not None or dtype is not None or header_bytes or big_endian:
            raise InvalidArgument("dims, dtype, header_bytes and big_endian are for raw files, not arrays")
        name = _volume_array(source, "source")
        _choice(nonfinite, "nonfinite", ("error", "zero", "clamp"))
        report = _tamr.compress_array(source, output, o, name, _spacing(spacing), nonfinite, progress, message)
    elif isinstance(source, (str, bytes, os.PathLike)):
        if spacing is not None:
            raise InvalidArgument("spacing is for arrays: a file states its own")
        options = _open_options(dims, dtype, header_bytes, big_endian, nonfinite)
        source = _path(source, "source")
        if os.path.exists(source) and os.path.exists(output) and os.path.samefile(source, output):
            raise InvalidArgument(f"the output {output} is the input: it would be replaced")
        report = _tamr.compress_path(source, output, o, options, progress, message)
    else:
        raise TypeError(f"source must be a numpy array or a path, not {type(source).__name__} "
                        "(numpy.asarray converts array-likes)")
    report["dtype"] = _NUMPY_TYPES[report["dtype"]]
    report["path"] = str(report["path"])
    return report


def _default_message(text):
    if text.startswith("warning: "):
        # stacklevel 3: the caller of compress (the extension's frame is not Python's)
        warnings.warn("tamr: " + text[len("warning: "):], RuntimeWarning, stacklevel=3)


# ---- Volume files ---------------------------------------------------------------------------

def read_volume(path, *, dims=None, dtype=None, header_bytes=0, big_endian=False, nonfinite="error"):
    """Reads a whole volume file as a new array of shape (z, y, x) and the file's sample type.

    path: any input tamr reads (see compress). dims (x, y, z, as --dims) and dtype (a numpy
    dtype) are required for raw files; header_bytes skips a header, big_endian gives the byte
    order of raw samples; nonfinite is "error", "zero" or "clamp".
    Samples pass through float32: 32-bit integers beyond 2^24 and float64 values come back
    rounded to float32 precision.
    Raises FileNotFoundError, tamr.FormatError, ValueError (missing dims or dtype for a raw
    file), tamr.Unsupported (a format this build lacks).
    """
    options = _open_options(dims, dtype, header_bytes, big_endian, nonfinite)
    return _tamr.read_volume(_path(path, "path"), options)


def volume_info(path, *, dims=None, dtype=None, header_bytes=0, big_endian=False, nonfinite="error"):
    """What read_volume(path, ...) would give, without reading the samples: {"shape" (z, y, x),
    "dtype", "spacing" (sz, sy, sx), "format", "value_range" (the header's, or None), "name"}."""
    options = _open_options(dims, dtype, header_bytes, big_endian, nonfinite)
    info = _tamr.volume_info(_path(path, "path"), options)
    info["dtype"] = _NUMPY_TYPES[info["dtype"]]
    return info


def write_volume(path, array, spacing=None):
    """Writes a 3-D array (z, y, x) of any of tamr's sample types, any memory order, to a volume
    file chosen by the extension: .raw, .nrrd, .nhdr (+ .raw), .tif/.tiff. spacing: (sz, sy, sx).

    The file appears complete or not at all (temporary file, renamed). Samples pass through
    float32 (see read_volume). Raises ValueError for another extension, tamr.Unsupported for
    .tif in a build without TIFF, OSError when the disk refuses.
    """
    name = _volume_array(array, "array")
    _tamr.write_volume(_path(path, "path"), array, name, _spacing(spacing))
