#!/usr/bin/env bash
# Regenerates docs/flips/ (the tables and the plot docs/flips.md quotes, issue 22) from real runs:
#   srd eval correspondence on all 11 BIM classes with the flip detector recorded on every pair and
#   the repair's candidates on every pair (+repair), then srd eval loco (the partial search's
#   weights and the SRD metric on a grid, for leave-one-class-out), then srd eval flips (the unseen
#   sets), then docs/flips_calibration.py (the detector's calibration:
#   docs/results/flips_calibration.*), docs/flips_report.py, docs/loco_report.py (docs/results/loco.*) and gnuplot. The
#   remeshed meshes are kept in $SRD_REMESH_CACHE (default /tmp/srd-remesh), outside the repository.
#   bash docs/make_flips.sh                 # about 100 minutes on 2 shared cores at load ~14
#   SKIP_FLIPS=1 SKIP_LOCO=1 bash docs/make_flips.sh   # not srd eval flips / loco (keeps their JSON)
#   REPORT_ONLY=1 bash docs/make_flips.sh   # only the tables and the plots, from docs/flips/*.json
set -euo pipefail
cd "$(dirname "$0")/.."
data="${SRD_DATA:-$(cd .. && pwd)/shared/data/shrec07}"
out=docs/flips
mkdir -p "$out"
if [ "${REPORT_ONLY:-0}" != 1 ]; then
  cmake --build build -j"$(nproc)" --target srd
  srd=build/client/srd
  # Evaluation geodesics with 1 Steiner point per edge, as srd eval flips (srd eval correspondence's
  # default is 3: pliers, partial, within 0.25 0.643 here against 0.657 in docs/results.md).
  methods=paper,partial,paper+repair,partial+repair
  # CONSENSUS=1: also partial+consensus, whose consensus_candidate lets docs/loco_report.py replay
  # every margin (4,180 extra partial searches, the ants' ~2 s each: about an hour more at load 15).
  [ "${CONSENSUS:-0}" = 1 ] && methods="$methods,partial+consensus"
  # One class at a time into $SRD_FLIPS_CACHE (default /tmp/srd-flips, outside the repository),
  # a class already there is not rerun (delete the cache after changing the matcher), then merged:
  # a stopped run keeps its finished classes. The whole run needs ~60 CPU minutes (the +repair
  # candidates' dense maps), more than one session had in one go.
  cache="${SRD_FLIPS_CACHE:-/tmp/srd-flips}"
  mkdir -p "$cache"
  classes=(human hand armadillo glasses airplane ant teddy plier fish bird fourleg)
  for cls in "${classes[@]}"; do
    [ -s "$cache/correspondence_$cls.json" ] && { echo "== $cls: cached" >&2; continue; }
    echo "== srd eval correspondence --classes $cls ($(date -u +%H:%M:%S))" >&2
    $srd eval correspondence --data "$data" --classes "$cls" \
      --methods "$methods" --validate-exact 0 --steiner-points 1 \
      --out "$cache/correspondence_$cls.json.part" --table "$cache/correspondence_$cls.md"
    mv "$cache/correspondence_$cls.json.part" "$cache/correspondence_$cls.json"
  done
  /usr/bin/python3 docs/merge_correspondence.py "$out/correspondence.json" "$out/correspondence.md" \
    "${classes[@]/#/$cache/correspondence_}"
  [ "${SKIP_LOCO:-0}" = 1 ] || $srd eval loco --data "$data" --steiner-points 1 \
    --out "$out/loco_grid.json" --table "$out/loco_grid.md"
  [ "${SKIP_FLIPS:-0}" = 1 ] || $srd eval flips --data "$data" --cache "${SRD_REMESH_CACHE:-/tmp/srd-remesh}" \
    --out "$out/flips.json" --table "$out/flips.md"
fi
# The calibration first: docs/flips_report.py replays the repair at the threshold it chose.
/usr/bin/python3 docs/flips_calibration.py "$out/correspondence.json" docs/results > /dev/null
/usr/bin/python3 docs/flips_report.py "$out" > /dev/null
loco_grid="$out/loco_grid.json"; [ -f "$loco_grid" ] || loco_grid=-
/usr/bin/python3 docs/loco_report.py "$loco_grid" "$out/correspondence.json" docs/results > /dev/null
for plot in "$out/detector" docs/results/flips_calibration; do
  gnuplot "$plot.gp"
  rsvg-convert -b white -o "$plot.png" "$plot.svg"
done
echo "wrote $out/tables.md, docs/results/flips_calibration.md, docs/results/loco.md and their plots" >&2
