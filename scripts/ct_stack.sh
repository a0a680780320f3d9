#!/bin/sh
# A large, heterogeneous 8-bit volume from the shared real ones, for measuring what grows with
# the volume (the target searches on a sample of the slabs: docs/decisions.md, "Trials on a
# sample of the slabs"): the embryo, the bonsai, the LIDC chest CT, the foot, the aneurism and
# the engine stacked in z, 256 x 256 x 1285 u8 (84 M voxels, 80 MiB), raw, x fastest.
#   scripts/ct_stack.sh OUT.raw [build/release/src/apps/tamr] [../shared/data]
# then e.g. tamr compress OUT.raw --dims 256,256,1285 --type u8 -o x.tamr --psnr 45
# The Open SciVis volumes are ZFP copies (float, a little ringing): clamped to 0..255 and rounded.
set -eu
OUT=$1
T=${2:-build/release/src/apps/tamr}
DATA=${3:-../shared/data}
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
$T -q convert "$DATA/embryo_256x256x256_uint8.nrrd" "$WORK/0.raw" --type f32
$T -q convert "$DATA/scivis-zfp/bonsai_256x256x256_float8.zfp" "$WORK/1.raw" --type f32
$T -q convert "$DATA/lidc2_chest_ct_256x256x133_uint8.nrrd" "$WORK/2.raw" --type f32
$T -q convert "$DATA/scivis-zfp/foot_256x256x256_float8.zfp" "$WORK/3.raw" --type f32
$T -q convert "$DATA/scivis-zfp/aneurism_256x256x256_float8.zfp" "$WORK/4.raw" --type f32
$T -q convert "$DATA/scivis-zfp/engine_256x256x128_float8.zfp" "$WORK/5.raw" --type f32
/usr/bin/python3 - "$WORK" "$OUT" <<'PY'
import sys
import numpy as np
work, out = sys.argv[1], sys.argv[2]
parts = [np.clip(np.fromfile(f"{work}/{i}.raw", dtype=np.float32), 0, 255) for i in range(6)]
np.concatenate(parts).round().astype(np.uint8).tofile(out)
PY
echo "$OUT: 256 x 256 x 1285 u8"
