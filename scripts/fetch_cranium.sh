#!/usr/bin/env bash
# Obtains the Cranium CT (256x256x108 int16, Hounsfield units) from Debian's
# invesalius-examples package and writes it as NRRD.
#   scripts/fetch_cranium.sh [OUT.nrrd]      (default: data/cranium.nrrd)
# The package is downloaded (apt-get download), not installed. Exit status 3 means it could not
# be had (no network, no package): tests that need it skip.
set -euo pipefail
out=${1:-data/cranium.nrrd}
[ -s "$out" ] && exit 0
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
if ! apt-get download invesalius-examples >/dev/null 2>&1; then
  echo "fetch_cranium: cannot download the Debian package invesalius-examples" >&2
  exit 3
fi
dpkg-deb -x invesalius-examples_*.deb pkg
inv=$(find pkg -name Cranium.inv3 | head -n 1)
[ -n "$inv" ] || { echo "fetch_cranium: Cranium.inv3 is not in the package" >&2; exit 3; }
mkdir project
tar xzf "$inv" -C project
plist=$(find project -name main.plist | head -n 1)
matrix=$(find project -name matrix.dat | head -n 1)
# main.plist: <key>shape</key> (z, y, x) and <key>spacing</key> (x, y, z) as plist arrays.
values() { awk -v key="$1" '$0 ~ "<key>"key"</key>" {grab=1; next} grab && /<\/array>/ {exit}
  grab && /<(integer|real)>/ {gsub(/.*<(integer|real)>|<\/(integer|real)>.*/, ""); printf "%s ", $0}' "$plist"; }
read -r sz sy sx <<<"$(values shape)"
read -r dx dy dz <<<"$(values spacing)"
dtype=$(awk '/<key>dtype<\/key>/ {getline; gsub(/.*<string>|<\/string>.*/, ""); print; exit}' "$plist")
[ "$dtype" = "int16" ] || { echo "fetch_cranium: matrix.dat is $dtype, expected int16" >&2; exit 3; }
expected=$((sx * sy * sz * 2))
actual=$(stat -c %s "$matrix")
[ "$actual" -eq "$expected" ] || { echo "fetch_cranium: matrix.dat has $actual bytes, shape needs $expected" >&2; exit 3; }
cd - >/dev/null
mkdir -p "$(dirname "$out")"
{
  printf 'NRRD0004\n# Cranium CT (Hounsfield units) from Debian invesalius-examples (Cranium.inv3), GPL-2\n'
  printf 'type: int16\ndimension: 3\nsizes: %s %s %s\nspacings: %s %s %s\nendian: little\nencoding: raw\n\n' \
    "$sx" "$sy" "$sz" "$dx" "$dy" "$dz"
  cat "$work/$matrix"
} >"$out.partial"
mv "$out.partial" "$out"
echo "fetch_cranium: wrote $out (${sx}x${sy}x${sz} int16, spacing $dx $dy $dz)" >&2
