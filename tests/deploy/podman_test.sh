#!/usr/bin/env bash
# The image end to end (opt-in: SRD_PODMAN_TEST=1): deploy/build-image builds it — the whole
# project compiled inside the image, about half an hour on 2 shared cores, far too slow for every
# CI run — then two srd-server shards and srd-router run as containers on the host network,
# SHREC'07 meshes 1-12 are ingested through the
# router with the image's own srd, and retrieved through it: whole answers, partial false.
# Exits 77 (ctest: skipped) unless opted in and podman is present. SRD_PODMAN_IMAGE=TAG uses an
# image already built instead.
set -euo pipefail
cd "$(dirname "$0")/../.."
if [ "${SRD_PODMAN_TEST:-}" != 1 ]; then
  echo "SKIP: set SRD_PODMAN_TEST=1 (it builds the whole project inside the image: too slow for every run)"
  exit 77
fi
if ! command -v podman >/dev/null; then
  echo "SKIP: no podman (bash .ci/deps --deploy installs it)"
  exit 77
fi
image="${SRD_PODMAN_IMAGE:-}"
if [ -z "$image" ]; then
  image=srd:podman-test
  deploy/build-image "$image"
fi
run="srd-test-$$"
base=$(( 20000 + RANDOM % 20000 ))
s0="127.0.0.1:$base" s1="127.0.0.1:$((base + 1))" router="127.0.0.1:$((base + 2))"
meshes="$(mktemp -d)" stores="$(mktemp -d)"
cleanup() {
  podman rm -f "$run-s0" "$run-s1" "$run-router" >/dev/null 2>&1 || true
  rm -rf "$meshes" "$stores"
}
trap cleanup EXIT
srd() { podman run --rm --network host -v "$meshes:/meshes:ro" --entrypoint /usr/local/bin/srd "$image" "$@"; }

for i in 0 1; do
  addr="127.0.0.1:$((base + i))"
  mkdir -m 1777 "$stores/s$i"   # the image's user (uid 10001) writes its store there
  podman run -d --name "$run-s$i" --network host -v "$stores/s$i:/data" "$image" \
    --db /data/db --listen "$addr" --max-k 256 --quiet >/dev/null
done
podman run -d --name "$run-router" --network host --entrypoint /usr/local/bin/srd-router "$image" \
  --shards "$s0,$s1" --listen "$router" --quiet >/dev/null
for _ in $(seq 60); do srd health --server "$router" >/dev/null 2>&1 && break; sleep 1; done
srd health --server "$router"
# The image's HEALTHCHECK is srd health on the default port; podman's timers need systemd (absent
# here) and the shards listen on other ports, so run the same command inside a shard by hand.
podman image inspect "$image" --format '{{.Config.Healthcheck.Test}}' | grep -q "srd health"
podman exec "$run-s0" /usr/local/bin/srd health --server "$s0"

data="${SRD_DATA_DIR:-/work/shared/data}/shrec07/meshes"
if [ ! -f "$data/1.off" ]; then
  echo "SKIP: no SHREC'07 meshes at $data"
  exit 77
fi
for i in $(seq 1 12); do cp "$data/$i.off" "$meshes/"; done   # a temporary copy, outside the repository
query=1
chmod -R a+rX "$meshes"
srd ingest /meshes --server "$router"
out="$(srd retrieve "$query" -k 5 --json --server "$router")"
echo "$out"
echo "$out" | /usr/bin/python3 -c '
import json, sys
r = json.load(sys.stdin)
assert len(r["hits"]) == 5, r
assert r["partial"] is False and r["missing_shards"] == [], r
assert r["considered"] == 11, r
print("podman test: 12 meshes through the router over 2 shard containers, 5 hits, whole answer")'
