#!/bin/sh
# Regenerates the images and frame statistics of docs/results/rendering.md on this machine:
#   scripts/render_figures.sh [build/release/src/apps/tamr] [../shared/data]
# Needs the shared volumes (cranium CT, the bonsai of the Open SciVis set); writes into
# docs/results/rendering/ and a work folder under /tmp.
set -eu
T=${1:-build/release/src/apps/tamr}
DATA=${2:-../shared/data}
OUT=docs/results/rendering
WORK=${TMPDIR:-/tmp}/tamr_render_figures
mkdir -p "$OUT" "$WORK"
R="$T -q render"

$T -q compress "$DATA/cranium_ct_256x256x108_int16.nrrd" -o "$WORK/cranium.tamr" --model global
$T -q compress "$DATA/scivis-zfp/bonsai_256x256x256_float8.zfp" -o "$WORK/bonsai.tamr" --model global --brick 32

# The cranium: the rank slider (every brick at K), three feature scales with the bricks drawn,
# the modes, a clip plane.
for k in 8 16 32; do
  $R "$WORK/cranium.tamr" -o "$OUT/cranium_global_k$k.png" --size 320x320 --tf bone --camera 200,15,2.0 --rank $k
done
for e in 300 200 60; do
  $R "$WORK/cranium.tamr" -o "$OUT/cranium_fs$e.png" --size 320x320 --tf bone --camera 200,15,2.8 --feature-scale $e --mode bricks
done
for m in dvr mip iso normals; do
  $R "$WORK/cranium.tamr" -o "$OUT/cranium_$m.png" --size 320x320 --tf bone --camera 200,15,2.0 --mode $m --iso 0.55
done
$R "$WORK/cranium.tamr" -o "$OUT/cranium_clip.png" --size 320x320 --tf bone --camera 200,15,2.0 --mode iso --iso 0.55 \
  --clip-plane 0,0,1,0.55

# The bonsai (a classic dataset): three feature scales with the bricks drawn, and the modes.
for e in 12 6 2; do
  $R "$WORK/bonsai.tamr" -o "$OUT/bonsai_fs$e.png" --size 320x320 --tf "$OUT/bonsai_tf.json" --camera 30,15,2.6 --feature-scale $e \
    --mode bricks
done
for m in dvr mip iso; do
  $R "$WORK/bonsai.tamr" -o "$OUT/bonsai_$m.png" --size 320x320 --tf "$OUT/bonsai_tf.json" --camera 30,15,2.0 --mode $m --iso 0.35
done

# Frame statistics along paths: a zoom into the bonsai's crown (a keyframe file) with converged
# frames, and the same interactive (at most 8 bricks enter a frame; the image refines), both
# under a 16 MiB brick cache (about 120 of the 585 bricks).
$R "$WORK/bonsai.tamr" -o "$WORK/zc_%03d.png" --size 256x256 --tf "$OUT/bonsai_tf.json" --feature-scale 4 \
  --path "$OUT/bonsai_zoom.json" --frames 12 --gpu-budget 16MiB --stats "$OUT/zoom_converged.csv"
$R "$WORK/bonsai.tamr" -o "$WORK/zi_%03d.png" --size 256x256 --tf "$OUT/bonsai_tf.json" --feature-scale 4 \
  --path "$OUT/bonsai_zoom.json" --frames 12 --gpu-budget 16MiB --interactive --bricks-per-frame 8 \
  --stats "$OUT/zoom_interactive.csv"
cp "$WORK/zi_001.png" "$OUT/bonsai_interactive_first.png"
cp "$WORK/zi_004.png" "$OUT/bonsai_interactive_mid.png"
cp "$WORK/zi_011.png" "$OUT/bonsai_interactive_last.png"
cp "$WORK/zc_011.png" "$OUT/bonsai_converged_last.png"
# The two upload paths on one converged frame of every leaf.
$R "$WORK/bonsai.tamr" -o "$WORK/up_gpu.png" --size 256x256 --tf "$OUT/bonsai_tf.json" --level 0 --upload gpu \
  --stats "$OUT/upload_gpu.csv"
$R "$WORK/bonsai.tamr" -o "$WORK/up_cpu.png" --size 256x256 --tf "$OUT/bonsai_tf.json" --level 0 --upload cpu \
  --stats "$OUT/upload_cpu.csv"
echo "wrote $OUT"
