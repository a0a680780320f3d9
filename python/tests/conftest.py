# Shared inputs of the Python module's tests: analytic volumes, small containers of each kind,
# and the tamr executable (env TAMR_EXECUTABLE, set by CTest) for comparisons with the CLI.

import os
import subprocess

import numpy as np
import pytest

import tamr

SHAPE = (30, 36, 40)  # z, y, x: not a multiple of any brick edge

# A span of values per sample type that fills most of the type.
SPANS = {
    np.uint8: (0, 250), np.int8: (-120, 120), np.uint16: (0, 60000), np.int16: (-30000, 30000),
    np.uint32: (0, 4_000_000_000), np.int32: (-2_000_000_000, 2_000_000_000),
    np.float32: (-1.0, 1.0), np.float64: (-1000.0, 1000.0),
}
DTYPES = list(SPANS)


def smooth_volume(dtype=np.int16, shape=SHAPE):
    """An analytic smooth field of `shape` (z, y, x) spanning SPANS[dtype], C order."""
    z, y, x = np.meshgrid(*[np.linspace(0, 1, n) for n in shape], indexing="ij")
    # Separable terms plus one that is not, so that truncation to low ranks shows.
    f = np.sin(3 * x + 1) * np.cos(2 * y) + 0.5 * np.sin(4 * z + 2 * x) + 0.3 * np.sin(9 * x * y + 7 * x * z * z)
    f = (f - f.min()) / (f.max() - f.min())
    lo, hi = SPANS[dtype]
    v = lo + f * (hi - lo)
    return np.round(v).astype(dtype) if np.dtype(dtype).kind in "iu" else v.astype(dtype)


@pytest.fixture(scope="session")
def volume():
    return smooth_volume(np.int16)


# Three levels each (brick 16); model 2 with LOD ranks; a coded (rate–distortion) container.
CONTAINER_OPTIONS = {
    "bricked": dict(model="bricked", brick=16, rank=10),
    "global": dict(model="global", brick=16, rank=12, lod_ranks=[4, 8, 12]),
    "coded": dict(model="bricked", brick=16, psnr=50),
}


@pytest.fixture(scope="session")
def containers(tmp_path_factory, volume):
    """{kind: path} of containers of `volume` for every kind of CONTAINER_OPTIONS."""
    folder = tmp_path_factory.mktemp("containers")
    paths = {}
    for kind, options in CONTAINER_OPTIONS.items():
        paths[kind] = str(folder / f"{kind}.tamr")
        tamr.compress(volume, paths[kind], **options)
    return paths


@pytest.fixture(scope="session")
def tamr_cli():
    """run(*args): runs the tamr executable, returns its CompletedProcess (stdout, stderr)."""
    executable = os.environ.get("TAMR_EXECUTABLE")
    if not executable:
        pytest.skip("TAMR_EXECUTABLE is not set (CTest sets it to the built tamr)")

    def run(*args):
        done = subprocess.run([executable, *map(str, args)], capture_output=True, text=True)
        assert done.returncode == 0, f"tamr {' '.join(map(str, args))}: {done.stderr}"
        return done

    return run
