#!/usr/bin/env bash
# The viewer's bundle (docs/viewer.md): the page's own files and three.js from npm, copied into
# OUT, which the build embeds into srd-server (embed.cmake). No CDN; nothing is fetched at run time.
#   bundle.sh SRC OUT [VENDOR]
# SRC: this folder. OUT: the bundle folder in the build tree. three.js comes from VENDOR when
# given (a folder holding three.module.js, three.core.js and OrbitControls.js: the way to build
# with npm's registry unreachable), otherwise from `npm ci` of SRC/package-lock.json into
# OUT/../viewer-npm (npm's own cache first: --prefer-offline). A bundle already built is kept
# unless package-lock.json changed (the build reruns this script only then, or when a page file
# changed, which needs no npm).
set -euo pipefail
src=$1
out=$2
vendor=${3:-}
files=(three.module.js three.core.js OrbitControls.js)
mkdir -p "$out/vendor"
if [ -n "$vendor" ]; then
  for f in "${files[@]}"; do
    [ -f "$vendor/$f" ] || { echo "bundle.sh: SRD_VIEWER_VENDOR=$vendor has no $f" >&2; exit 1; }
    cp "$vendor/$f" "$out/vendor/$f"
  done
else
  npm_dir="$out/../viewer-npm"
  stamp="$npm_dir/package-lock.json"
  if ! cmp -s "$src/package-lock.json" "$stamp" || [ ! -f "$npm_dir/node_modules/three/build/three.module.js" ]; then
    command -v npm >/dev/null || { echo "bundle.sh: npm is missing (Debian: npm), or give -DSRD_VIEWER_VENDOR=DIR" >&2; exit 1; }
    mkdir -p "$npm_dir"
    cp "$src/package.json" "$src/package-lock.json" "$npm_dir/"
    if ! (cd "$npm_dir" && npm ci --prefer-offline --no-audit --no-fund --loglevel=error); then
      echo "bundle.sh: npm ci failed (npm's registry unreachable?). Build with a bundle present:" >&2
      echo "  -DSRD_VIEWER_VENDOR=DIR (three.module.js, three.core.js, OrbitControls.js of three $(sed -n 's/.*"three": "\(.*\)".*/\1/p' "$src/package.json")), or -DSRD_VIEWER=OFF" >&2
      exit 1
    fi
  fi
  three="$npm_dir/node_modules/three"
  cp "$three/build/three.module.js" "$three/build/three.core.js" "$out/vendor/"
  cp "$three/examples/jsm/controls/OrbitControls.js" "$out/vendor/"
  cp "$three/LICENSE" "$out/vendor/three.LICENSE"
fi
cp "$src/index.html" "$src/viewer.js" "$src/viewer.css" "$out/"
