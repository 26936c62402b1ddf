#!/usr/bin/env bash
# The viewer's pictures in docs/images/ and its draw times (docs/viewer.md): srd-server --http on a
# temporary store with SHREC'07 humans 1-6 (read in place, never copied), headless Chromium
# screenshots of /?match=1,2 and /?retrieve=1, then the real draw time of the match view of two
# ~10k-vertex humans (2 and 6: 10050 and 10098 vertices) by tests/viewer_render_time.mjs.
#   bash docs/make_viewer_images.sh [BUILD_DIR] [DATA_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
data=${2:-../shared/data}
meshes="$data/shrec07/meshes"
[ -f "$meshes/1.off" ] || { echo "no SHREC'07 meshes in $meshes" >&2; exit 1; }
tmp=$(mktemp -d)
"$build/server/srd-server" --db "$tmp/db" --listen 127.0.0.1:0 --http 127.0.0.1:0 --quiet > "$tmp/out" 2> "$tmp/log" &
pid=$!
trap 'kill -TERM $pid 2>/dev/null || true; wait $pid 2>/dev/null || true; rm -rf "$tmp"' EXIT
for _ in $(seq 100); do grep -q '^http ' "$tmp/out" 2>/dev/null && break; sleep 0.1; done
grpc=$(sed -n 's/^listening //p' "$tmp/out")
http=$(sed -n 's/^http //p' "$tmp/out")
"$build/client/srd" ingest "$meshes"/{1,2,3,4,5,6}.off --server "$grpc" | tail -1
shot() {  # URL-QUERY PNG
  chromium --headless --no-sandbox --use-angle=swiftshader --enable-unsafe-swiftshader --no-first-run \
    --hide-scrollbars --window-size=1400,800 --virtual-time-budget=8000 --user-data-dir="$tmp/chromium" \
    --screenshot="$2" "http://$http/$1" 2> /dev/null
  echo "wrote $2"
}
shot "?match=1,2" docs/images/viewer_match_1_2.png
shot "?retrieve=1&chirality=any" docs/images/viewer_retrieve_1.png
echo "== real draw time, load average $(cut -d' ' -f1-3 /proc/loadavg)"
node tests/viewer_render_time.mjs "http://$http/?match=2,6" 5
