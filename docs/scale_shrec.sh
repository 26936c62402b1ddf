#!/usr/bin/env bash
# The 220 SHREC'07 meshes through srd-server (docs/scale.md): RSS of an empty store's server,
# RSS right after ingesting them, the store's disk (as written and compacted by the restart's
# flush), and RSS after a restart once the store is loaded and listed.
#   bash docs/scale_shrec.sh BUILD_DIR DATA_DIR [WORK_DIR]   -> one JSON line on stdout
set -euo pipefail
build=${1:?build dir}; data=${2:?data dir}; work=${3:-$(mktemp -d)}
db=$work/shrec-db; rm -rf "$db"
rss() { awk '/VmRSS/ {printf "%.1f", $2/1024}' /proc/$1/status; }
start() {
  "$build/server/srd-server" --db "$db" --listen 127.0.0.1:0 --quiet > "$work/out" 2> "$work/err" &
  pid=$!
  for _ in $(seq 600); do grep -q listening "$work/out" 2>/dev/null && break; sleep 0.1; done
  addr=$(sed -n 's/^listening //p' "$work/out")
}
stop() { kill -TERM "$pid"; wait "$pid" || true; }
start; empty=$(rss $pid)
t0=$(date +%s.%N)
"$build/client/srd" ingest "$data/shrec07/meshes" --server "$addr" --json > "$work/ingest.json"
t1=$(date +%s.%N)
after_ingest=$(rss $pid)
stop
disk_written=$(du -sb "$db" | cut -f1)
start
"$build/client/srd" list --server "$addr" --json > /dev/null
after_restart=$(rss $pid)
n=$("$build/client/srd" stats --server "$addr" --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["stored_shapes"])')
stop
disk=$(du -sb "$db" | cut -f1)
echo "{\"shapes\": $n, \"rss_empty_mb\": $empty, \"rss_after_ingest_mb\": $after_ingest, \"rss_after_restart_mb\": $after_restart, \"ingest_s\": $(echo "$t1 - $t0" | bc), \"disk_mb_written\": $(echo "scale=1; $disk_written/1048576" | bc), \"disk_mb\": $(echo "scale=1; $disk/1048576" | bc)}"
