#!/usr/bin/env bash
# The viewer's bundle (docs/viewer.md): the page's files, with viewer.js and the parts of three.js it
# uses bundled and minified by esbuild (Debian esbuild) into one module, written to OUT, which the
# build embeds into srd-server (embed.cmake). No CDN; nothing is fetched at run time.
#   bundle.sh SRC OUT [VENDOR]
# SRC: this folder. OUT: the bundle folder in the build tree. three.js comes from VENDOR when given
# (a node_modules folder holding three at the locked version, e.g. another build tree's
# build/server/viewer-npm/node_modules: the way to build with npm's registry unreachable),
# otherwise from `npm ci` of SRC/package-lock.json into OUT/../viewer-npm, run only when that
# folder does not hold the locked install yet (npm's own cache first: --prefer-offline).
set -euo pipefail
src=$1
out=$2
vendor=${3:-}
command -v esbuild >/dev/null || { echo "bundle.sh: esbuild is missing (Debian: esbuild), or -DSRD_VIEWER=OFF" >&2; exit 1; }
version=$(sed -n 's/.*"three": "\(.*\)".*/\1/p' "$src/package.json")
if [ -n "$vendor" ]; then
  modules=$vendor
else
  npm_dir="$out/../viewer-npm"
  modules="$npm_dir/node_modules"
  if ! cmp -s "$src/package-lock.json" "$npm_dir/package-lock.json" || [ ! -f "$modules/three/package.json" ]; then
    command -v npm >/dev/null || { echo "bundle.sh: npm is missing (Debian: npm), or give -DSRD_VIEWER_VENDOR=DIR" >&2; exit 1; }
    mkdir -p "$npm_dir"
    cp "$src/package.json" "$src/package-lock.json" "$npm_dir/"
    if ! (cd "$npm_dir" && npm ci --prefer-offline --no-audit --no-fund --loglevel=error); then
      rm -f "$npm_dir/package-lock.json"
      echo "bundle.sh: npm ci failed (npm's registry unreachable?). Build with the bundle's sources present:" >&2
      echo "  -DSRD_VIEWER_VENDOR=DIR (a node_modules folder holding three $version), or -DSRD_VIEWER=OFF" >&2
      exit 1
    fi
  fi
fi
found=$(sed -n 's/^ *"version": "\(.*\)".*/\1/p' "$modules/three/package.json" 2>/dev/null | head -1)
[ "$found" = "$version" ] || { echo "bundle.sh: $modules/three is '${found:-missing}', not three $version" >&2; exit 1; }
mkdir -p "$out"
NODE_PATH="$modules" esbuild "$src/viewer.js" --bundle --minify --format=esm --target=es2020 --log-level=warning \
  --outfile="$out/viewer.js"
cp "$src/index.html" "$src/viewer.css" "$out/"
