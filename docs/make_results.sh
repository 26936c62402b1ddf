#!/usr/bin/env bash
# Regenerates docs/results.md and its plots from real runs: builds srd if needed, runs
# `srd eval permutation` and `srd eval correspondence` on the SHREC'07 data (read in place from
# $SRD_DATA, default ../shared/data/shrec07), writes the JSON and tables to docs/results/, plots
# the KLF11 curves with gnuplot (SVG) and assembles docs/results.md (targets checked from the
# JSON, the analysis from docs/results_notes.md), and converts every SVG to PNG.
#   bash docs/make_results.sh            # human, hand, armadillo (about 12 minutes on 2 cores)
#   EXTRA=1 bash docs/make_results.sh    # also the other 8 BIM classes as extra rows (about 35)
#   REPORT_ONLY=1 bash docs/make_results.sh   # only the report and plots, from docs/results/*.json
set -euo pipefail
cd "$(dirname "$0")/.."
data="${SRD_DATA:-$(cd .. && pwd)/shared/data/shrec07}"
out=docs/results
mkdir -p "$out"
if [ "${REPORT_ONLY:-0}" != 1 ]; then
  if [ ! -x build/client/srd ]; then
    cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
  fi
  cmake --build build -j"$(nproc)" --target srd
  srd=build/client/srd

  classes=human,hand,armadillo
  [ "${EXTRA:-0}" = 1 ] && classes=human,hand,armadillo,glasses,airplane,ant,teddy,plier,fish,bird,fourleg

  echo "== srd eval permutation" >&2
  /usr/bin/time -f "%e s wall" -o "$out/permutation.time" \
    $srd eval permutation --data "$data" --out "$out/permutation.json" --table "$out/permutation.md"
  echo "== srd eval permutation --binning soft (the binning study)" >&2
  /usr/bin/time -f "%e s wall" -o "$out/permutation_soft.time" \
    $srd eval permutation --data "$data" --binning soft --metrics l1,chi2 --out "$out/permutation_soft.json" \
    --table "$out/permutation_soft.md"
  echo "== srd eval permutation --gradient-weight 0 (the weighting study: area only, the paper's)" >&2
  /usr/bin/time -f "%e s wall" -o "$out/permutation_area.time" \
    $srd eval permutation --data "$data" --gradient-weight 0 --out "$out/permutation_area.json" \
    --table "$out/permutation_area.md"
  echo "== srd eval correspondence ($classes)" >&2
  /usr/bin/time -f "%e s wall" -o "$out/correspondence.time" \
    $srd eval correspondence --data "$data" --classes "$classes" --methods paper,exhaustive,partial,partial+consensus,paper+zoomout,exhaustive+zoomout,partial+zoomout,partial+consensus+zoomout,paper:any,exhaustive:any --out "$out/correspondence.json" \
    --table "$out/correspondence.md"
  # Compact (the same data, no indentation): indented, every pair's per-label errors pass 2 MB.
  /usr/bin/python3 -c 'import json, sys; d = json.load(open(sys.argv[1])); json.dump(d, open(sys.argv[1], "w"), separators=(",", ":"))' \
    "$out/correspondence.json"

fi

/usr/bin/python3 docs/results_report.py "$out" > docs/results.md
for plot in "$out"/klf11_*.gp "$out"/permutation_*.gp; do gnuplot "$plot"; done
# A PNG beside every SVG, so that a person or a test can look at each plot (librsvg2-bin).
for svg in "$out"/*.svg; do rsvg-convert -b white -o "${svg%.svg}.png" "$svg"; done
echo "wrote docs/results.md" >&2
