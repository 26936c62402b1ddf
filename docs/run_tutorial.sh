#!/usr/bin/env bash
# Runs every ```sh block of a tutorial page in order, in one bash shell, in a fresh temporary
# folder, against a build: a command that fails, or an output key that changed, fails the run.
#   bash docs/run_tutorial.sh BUILD_DIR [PAGE.md]      (default page: docs/getting-started.md)
# ctest runs it as Docs.GettingStarted (tests/CMakeLists.txt).
set -euo pipefail
source_dir=$(cd "$(dirname "$0")/.." && pwd)
build_dir=$(cd "${1:?usage: run_tutorial.sh BUILD_DIR [PAGE.md]}" && pwd)
page=${2:-$source_dir/docs/getting-started.md}
work=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$work"' EXIT

script="$work/tutorial.sh"
{
  echo 'set -euo pipefail'
  echo "export SRD_BUILD='$build_dir' SRD_SOURCE='$source_dir'"
  /usr/bin/python3 - "$page" <<'PY'
import re, sys
text = open(sys.argv[1]).read()
blocks = re.findall(r"^```sh\n(.*?)^```", text, flags=re.S | re.M)
if not blocks:
    sys.exit(f"{sys.argv[1]}: no sh blocks")
for i, block in enumerate(blocks, 1):
    print(f"echo '== block {i} of {len(blocks)}'")
    print(block)
PY
} > "$script"
cd "$work"
timeout 600 bash "$script"
echo "tutorial $(basename "$page"): every block ran"
