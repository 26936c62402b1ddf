#!/usr/bin/env bash
# Regenerates docs/flips/ (the tables and the plot docs/flips.md quotes, issue 22) from real runs:
#   srd eval correspondence on all 11 BIM classes with the flip detector recorded on every pair and
#   the repair's candidates on every pair (+repair), then srd eval flips (the unseen sets), then
#   docs/flips_report.py and gnuplot. The remeshed meshes are kept in $SRD_REMESH_CACHE
#   (default /tmp/srd-remesh), outside the repository.
#   bash docs/make_flips.sh                 # about 25 minutes on 2 shared cores
#   REPORT_ONLY=1 bash docs/make_flips.sh   # only the tables and the plot, from docs/flips/*.json
set -euo pipefail
cd "$(dirname "$0")/.."
data="${SRD_DATA:-$(cd .. && pwd)/shared/data/shrec07}"
out=docs/flips
mkdir -p "$out"
if [ "${REPORT_ONLY:-0}" != 1 ]; then
  cmake --build build -j"$(nproc)" --target srd
  srd=build/client/srd
  $srd eval correspondence --data "$data" \
    --classes human,hand,armadillo,glasses,airplane,ant,teddy,plier,fish,bird,fourleg \
    --methods paper,partial,paper+repair,partial+repair,partial+consensus --validate-exact 0 \
    --out "$out/correspondence.json" --table "$out/correspondence.md"
  $srd eval flips --data "$data" --cache "${SRD_REMESH_CACHE:-/tmp/srd-remesh}" \
    --out "$out/flips.json" --table "$out/flips.md"
fi
/usr/bin/python3 docs/flips_report.py "$out" > /dev/null
gnuplot "$out/detector.gp"
rsvg-convert -b white -o "$out/detector.png" "$out/detector.svg"
echo "wrote $out/tables.md and $out/detector.svg" >&2
