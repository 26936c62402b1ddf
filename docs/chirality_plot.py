#!/usr/bin/env python3
"""The margin plot of docs/chirality.md from `srd eval chirality --out F.json`.

For a threshold x on MatchResult::chirality_margin: the fraction of ordered pairs whose margin is at
least x (coverage) and the accuracy of the handedness decision among them, for the in-sample hands
(181-190 among themselves), the out-of-sample queries (191-200) and the humanoids. Writes
OUT/chirality_margin_*.dat and OUT/chirality_margin.gp; run gnuplot on the .gp for the SVG.
  python3 docs/chirality_plot.py docs/results/chirality.json docs/results
"""
import json
import sys


def main():
    data = json.load(open(sys.argv[1]))
    out = sys.argv[2]
    shapes = {s["name"]: s for s in data["shapes"]}
    groups = {"hands in-sample": [], "hands out-of-sample": [], "humanoids": []}
    for p in data["pairs"]:
        a, b = shapes[p["a"]], shapes[p["b"]]
        margin = p["margin"] if p["margin"] is not None else 0.0
        right = p["mirrored"] == p["truth_mirrored"]
        if a["group"] == "humanoid":
            groups["humanoids"].append((margin, right))
        elif a["in_sample"] and b["in_sample"]:
            groups["hands in-sample"].append((margin, right))
        elif not a["in_sample"]:
            groups["hands out-of-sample"].append((margin, right))
    colours = {"hands in-sample": "#1f77b4", "hands out-of-sample": "#d62728", "humanoids": "#2ca02c"}
    lines = []
    for name, pairs in groups.items():
        key = name.replace(" ", "_").replace("-", "_")
        with open(f"{out}/chirality_margin_{key}.dat", "w") as f:
            f.write("# threshold coverage accuracy\n")
            for i in range(0, 101):
                x = i / 100
                kept = [r for m, r in pairs if m >= x]
                if not kept:
                    break
                f.write(f"{x:.2f} {len(kept) / len(pairs):.4f} {sum(kept) / len(kept):.4f}\n")
        c = colours[name]
        lines.append(f"'{out}/chirality_margin_{key}.dat' using 1:3 with lines lc rgb '{c}' lw 2 dt 1 "
                     f"title '{name}: accuracy'")
        lines.append(f"'{out}/chirality_margin_{key}.dat' using 1:2 with lines lc rgb '{c}' lw 2 dt 2 "
                     f"title '{name}: coverage'")
    with open(f"{out}/chirality_margin.gp", "w") as f:
        f.write("set terminal svg size 760,400 dynamic font 'sans,11'\n")
        f.write(f"set output '{out}/chirality_margin.svg'\n")
        f.write("set title 'Handedness decisions kept at chirality_margin >= threshold' noenhanced\n")
        f.write("set xlabel 'chirality\\_margin threshold'\nset ylabel 'fraction'\n")
        f.write("set xrange [0:1]\nset yrange [0:1.02]\nset grid\n")
        f.write("set key outside right top vertical Left reverse noenhanced\n")
        f.write("plot " + ", \\\n     ".join(lines) + "\n")


if __name__ == "__main__":
    main()
