"""Merges per-class `srd eval correspondence` runs into one JSON and one table (docs/make_flips.sh).

  python3 docs/merge_correspondence.py OUT.json OUT.md RUN_PREFIX...   # RUN_PREFIX.json, RUN_PREFIX.md

The classes in the order given; "seconds" summed; "steiner_vs_exact" concatenated; the other
top-level fields (data, steiner_points_per_edge, matcher) must agree and are kept. Tables: the
first run's header once, then every run's rows.
"""
import json
import sys

out_json, out_md, prefixes = sys.argv[1], sys.argv[2], sys.argv[3:]
merged = None
table = []
for prefix in prefixes:
    run = json.load(open(prefix + ".json"))
    if merged is None:
        merged = {k: v for k, v in run.items()}
        merged["classes"] = {}
        merged["seconds"] = 0.0
        merged["steiner_vs_exact"] = []
    for key in ("data", "steiner_points_per_edge", "matcher"):
        if run.get(key) != merged.get(key):
            sys.exit(f"merge_correspondence: {prefix}.json: '{key}' differs from the first run's")
    for cls, methods in run["classes"].items():
        if cls in merged["classes"]:
            sys.exit(f"merge_correspondence: class {cls} comes twice")
        merged["classes"][cls] = methods
    merged["seconds"] += run.get("seconds", 0.0)
    merged["steiner_vs_exact"] += run.get("steiner_vs_exact", [])
    rows = [line for line in open(prefix + ".md") if line.startswith("|")]
    table += rows if not table else rows[2:]
# Compact: with every pair's per-label errors the indented file passes 2 MB.
json.dump(merged, open(out_json, "w"), separators=(",", ":"))
open(out_md, "w").write("".join(table))
