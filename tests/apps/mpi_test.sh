#!/usr/bin/env bash
# Distributed builds under a real mpirun (issue 18, docs/cluster.md), run by ctest as
# mpi.MpirunBuildsTheSingleProcessContainer: model 1 at -np 1, 2 and 3 (oversubscribed on a
# 2-core machine) on volumes whose dims no brick edge divides, fixed-rank and coded with a PSNR
# target (also searched on a sample of the slabs first), and a target that mixes error bounds on an 8-bit volume, each compared byte for byte
# with the single-process build; model 2 at -np 1 (byte
# for byte), 2 (reproducible, voxels within the stated bound; also in tiles) and 3 (coded); a rank killed
# mid-build fails the job and leaves the old output; commands that are not distributed refuse
# several ranks.
#   tests/apps/mpi_test.sh TAMR MPIRUN
set -euo pipefail
tamr=$1
mpirun=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
flags=(--oversubscribe)
# OpenMPI refuses root unless told (a CI container runs as root).
[ "$(id -u)" -eq 0 ] && flags+=(--allow-run-as-root)
fail() { echo "FAIL: $*" >&2; exit 1; }

volume=synthetic:procedural:100,90,200
"$tamr" compress $volume -o "$work/one.tamr" -q >/dev/null
"$tamr" compress $volume -o "$work/one-coded.tamr" --psnr 38 -q >/dev/null
for n in 1 2 3; do
  "$mpirun" "${flags[@]}" -np $n "$tamr" compress $volume -o "$work/n$n.tamr" --threads 1 >"$work/out$n.txt" 2>"$work/err$n.txt" ||
    { cat "$work/err$n.txt" >&2; fail "mpirun -np $n compress"; }
  cmp "$work/one.tamr" "$work/n$n.tamr" || fail "-np $n: the container differs from the single-process one"
  grep -q "tamr compress: $volume -> $work/n$n.tamr" "$work/out$n.txt" || fail "-np $n: no report on stdout"
  [ "$(grep -c '^tamr compress:' "$work/out$n.txt")" -eq 1 ] || fail "-np $n: more than one rank printed the report"
  echo "-np $n: byte for byte the single-process container"
done
"$mpirun" "${flags[@]}" -np 3 "$tamr" compress $volume -o "$work/coded.tamr" --psnr 38 --threads 1 >/dev/null 2>"$work/err.txt" ||
  { cat "$work/err.txt" >&2; fail "mpirun -np 3 compress --psnr 38"; }
cmp "$work/one-coded.tamr" "$work/coded.tamr" || fail "--psnr 38 -np 3: the container differs from the single-process one"
echo "--psnr 38 -np 3: byte for byte the single-process container"
# A search on a sample of the slabs first (--trial-sample): every rank builds its part of each
# sample too, and the container is still the single-process one.
"$tamr" compress $volume -o "$work/one-sampled.tamr" --psnr 38 --trial-sample 2 -q >/dev/null
"$mpirun" "${flags[@]}" -np 2 "$tamr" compress $volume -o "$work/sampled.tamr" --psnr 38 --trial-sample 2 --threads 1 \
  >/dev/null 2>"$work/err.txt" || { cat "$work/err.txt" >&2; fail "mpirun -np 2 compress --psnr 38 --trial-sample 2"; }
grep -q "sample builds on 1 in 2" "$work/err.txt" || fail "--trial-sample 2 -np 2: no sample builds said: $(cat "$work/err.txt")"
cmp "$work/one-sampled.tamr" "$work/sampled.tamr" || fail "--trial-sample 2 -np 2: the container differs from the single-process one"
echo "--psnr 38 --trial-sample 2 -np 2: byte for byte the single-process container"
"$tamr" extract "$work/coded.tamr" -o "$work/coded.raw" -q >/dev/null || fail "the distributed container does not extract"
# Mixed bounds (an 8-bit volume whose --psnr 40 keeps two error bounds brick by brick): the ranks
# gather each other's trades, so the distributed search mixes as one process does.
"$tamr" synth dental --size 96,96,96 --type u8 -o "$work/d8.nrrd" -q >/dev/null
"$tamr" compress "$work/d8.nrrd" -o "$work/d8-one.tamr" --psnr 40 --brick 32 2>"$work/d8-one.txt" >/dev/null
grep -q "by brick" "$work/d8-one.txt" || fail "--psnr 40 on the 8-bit dental volume kept no mixed bounds: $(cat "$work/d8-one.txt")"
"$mpirun" "${flags[@]}" -np 2 "$tamr" compress "$work/d8.nrrd" -o "$work/d8-two.tamr" --psnr 40 --brick 32 --threads 1 \
  >/dev/null 2>"$work/d8-two.txt" || { cat "$work/d8-two.txt" >&2; fail "mpirun -np 2 compress --psnr 40 (mixed bounds)"; }
cmp "$work/d8-one.tamr" "$work/d8-two.tamr" || fail "mixed bounds -np 2: the container differs from the single-process one"
echo "mixed bounds -np 2: byte for byte the single-process container"
# No temporary file left next to the outputs.
ls "$work" | grep -q partial && fail "a temporary file was left: $(ls "$work")"

# Not distributed: refused with a message, nothing run.
if "$mpirun" "${flags[@]}" -np 2 "$tamr" info "$work/one.tamr" >"$work/info.txt" 2>&1; then fail "mpirun -np 2 tamr info succeeded"; fi
grep -q "only tamr compress is distributed" "$work/info.txt" || fail "tamr info under -np 2: $(cat "$work/info.txt")"

# Model 2: -np 1 is the single-process container byte for byte; -np 2 gives the same bytes on
# every run, and voxels within round-off of one process (the bound of docs/decisions.md,
# "Distributed model 2"); -np 3 in the coded mode twice the same bytes, and it extracts.
"$tamr" compress $volume -o "$work/g-one.tamr" --model global -q >/dev/null
"$mpirun" "${flags[@]}" -np 1 "$tamr" compress $volume -o "$work/g1.tamr" --model global --threads 1 >/dev/null 2>"$work/err.txt" ||
  { cat "$work/err.txt" >&2; fail "mpirun -np 1 compress --model global"; }
cmp "$work/g-one.tamr" "$work/g1.tamr" || fail "model 2 -np 1: the container differs from the single-process one"
for run in a b; do
  "$mpirun" "${flags[@]}" -np 2 "$tamr" compress $volume -o "$work/g2$run.tamr" --model global --threads 1 >"$work/g.txt" 2>&1 ||
    { cat "$work/g.txt" >&2; fail "mpirun -np 2 compress --model global"; }
done
cmp "$work/g2a.tamr" "$work/g2b.tamr" || fail "model 2 -np 2: two runs wrote different bytes"
grep -q "rank 1: hooi" "$work/g.txt" || fail "model 2 -np 2: no per-rank phases: $(cat "$work/g.txt")"
# Voxels of two containers' level 0 within the bound of docs/decisions.md (label: what is compared).
within_bound() {
  "$tamr" extract "$1" -o "$work/a.raw" -q >/dev/null
  "$tamr" extract "$2" -o "$work/b.raw" -q >/dev/null
  /usr/bin/python3 - "$work/a.raw" "$work/b.raw" "$3" <<'PY' || fail "$3: voxels beyond the bound"
import sys, numpy as np
a, b = (np.fromfile(p, dtype=np.float32).astype(np.float64) for p in sys.argv[1:3])
span = a.max() - a.min()
worst, rms = np.abs(a - b).max() / span, np.sqrt(np.mean((a - b) ** 2)) / span
print(f"{sys.argv[3]}: voxels within {worst:.3g} of the range of one process ({rms:.3g} RMS)")
sys.exit(0 if a.shape == b.shape and worst < 5e-3 and rms < 1e-4 else 1)
PY
}
within_bound "$work/g-one.tamr" "$work/g2a.tamr" "model 2 -np 2"
for run in a b; do
  "$mpirun" "${flags[@]}" -np 3 "$tamr" compress $volume -o "$work/g3$run.tamr" --model global --psnr 40 --threads 1 >/dev/null 2>"$work/err.txt" ||
    { cat "$work/err.txt" >&2; fail "mpirun -np 3 compress --model global --psnr 40"; }
done
cmp "$work/g3a.tamr" "$work/g3b.tamr" || fail "model 2 -np 3 --psnr 40: two runs wrote different bytes"
mv "$work/g3a.tamr" "$work/g3.tamr"
"$tamr" extract "$work/g3.tamr" -o "$work/g3.raw" -q >/dev/null || fail "the distributed model-2 container does not extract"
echo "model 2: -np 1 byte for byte, -np 2 and -np 3 --psnr 40 reproducible"
# Model 2 in tiles (--memory below the plane's windows): -np 2 within the bound of one untiled process.
"$tamr" compress $volume -o "$work/t-one.tamr" --model global --brick 16 --rank 12 -q >/dev/null
"$mpirun" "${flags[@]}" -np 2 "$tamr" compress $volume -o "$work/t2.tamr" --model global --brick 16 --rank 12 --memory 3MiB \
  --threads 1 >"$work/t.txt" 2>&1 || { cat "$work/t.txt" >&2; fail "mpirun -np 2 compress --model global --memory 3MiB"; }
grep -q "tiles of" "$work/t.txt" || fail "model 2 -np 2 --memory 3MiB was not tiled: $(cat "$work/t.txt")"
within_bound "$work/t-one.tamr" "$work/t2.tamr" "model 2 -np 2 in tiles"
ls "$work" | grep -q partial && fail "a temporary file was left: $(ls "$work")"

# A rank killed mid-build (kill -9): the job fails with a message, the old output stays.
echo "the old container" >"$work/killed.tamr"
big=synthetic:procedural:256,256,600
"$mpirun" "${flags[@]}" -np 2 "$tamr" compress $big -o "$work/killed.tamr" --threads 1 >"$work/kill.txt" 2>&1 &
job=$!
victim=""
for _ in $(seq 1 100); do
  # The rank processes are mpirun's children; take the last one started.
  victim=$(pgrep -n -f "tamr compress $big -o $work/killed.tamr" || true)
  [ -n "$victim" ] && [ "$victim" != "$job" ] && [ "$(pgrep -c -f "tamr compress $big -o $work/killed.tamr")" -ge 3 ] && break
  sleep 0.1
done
[ -n "$victim" ] || fail "the ranks did not start"
sleep 1
kill -9 "$victim"
if wait $job; then fail "mpirun succeeded although a rank was killed"; fi
[ "$(cat "$work/killed.tamr")" = "the old container" ] || fail "the old output was changed"
grep -q "signal 9" "$work/kill.txt" || fail "no message about the killed rank: $(cat "$work/kill.txt")"
sleep 1
ls "$work" | grep -q partial && fail "the killed job left a temporary file: $(ls "$work")"
echo "a killed rank: the job fails ($(grep -m1 'signal 9' "$work/kill.txt" | head -c 100)), the old output stays"
echo "all mpirun checks passed"
