"""The flip detector calibrated on every KLF11 pair of the 11 BIM classes (issue 22, docs/flips.md).

  python3 docs/flips_calibration.py docs/flips/correspondence.json docs/results

Reads `srd eval correspondence` run on all 11 classes with paper, partial, partial+consensus,
paper+repair and partial+repair (docs/make_flips.sh). A pair is flagged when its
`orientation_consistency` (the dense map's; `sparse_orientation_consistency` for the sparse map)
is below the threshold; the ground truth is KLF11's `flipped`. The threshold is chosen on the
in-sample pairs only — both meshes among the first 10 of their class (meshes 1-10, 21-30, ...) —
by the best F1 (ties to the nearest 0.5), and reported on the out-of-sample pairs (both meshes
among 11-20) apart; pairs with one mesh of each half are reported as "mixed" and used for no
choice. Writes RESULTS/flips_calibration.md, .json, the gnuplot script and its data
(flips_calibration.gp; docs/make_flips.sh runs gnuplot and rsvg-convert).
"""
import json
import math
import os
import sys

corr = json.load(open(sys.argv[1]))
out = sys.argv[2]
GRID = [round(0.01 * i, 2) for i in range(1, 100)]
METHODS = [m for m in ("paper", "partial", "partial+consensus")
           if m in next(iter(corr["classes"].values()))]
REPAIR = [m for m in ("paper+repair", "partial+repair") if m in next(iter(corr["classes"].values()))]


def finite(x):
    return x is not None and not (isinstance(x, float) and math.isnan(x))


def half(mesh):
    return "in" if (mesh - 1) % 20 < 10 else "out"


def sample_of(p):
    a, b = half(p["source"]), half(p["target"])
    return a if a == b else "mixed"


def counts(rows, t):
    """rows: (consistency, flipped); unmeasured (None/NaN) counts as not flagged."""
    tp = fp = fn = tn = 0
    for c, flipped in rows:
        flag = finite(c) and c < t
        tp += flag and flipped
        fp += flag and not flipped
        fn += (not flag) and flipped
        tn += (not flag) and not flipped
    return tp, fp, fn, tn


def pr(tp, fp, fn):
    return (tp / (tp + fp) if tp + fp else float("nan"), tp / (tp + fn) if tp + fn else float("nan"))


def f1(tp, fp, fn, tn=0):
    return 2 * tp / (2 * tp + fp + fn) if tp else 0.0


def fmt(x):
    return "–" if not finite(x) else f"{x:.3f}"


def choose(rows):
    return max(GRID, key=lambda t: (f1(*counts(rows, t)), -abs(t - 0.5)))


# Every sample: (class, sample, consistency dense, sparse, flipped, origin).
samples = {}
for method in METHODS:
    samples[method] = [(cls, sample_of(p), p.get("orientation_consistency"), p.get("sparse_orientation_consistency"),
                        p["flipped"]) for cls, ms in corr["classes"].items() for p in ms[method]["pairs_detail"]]
# The repair's candidates: the other extreme assignments of the sign search / the partial search,
# each a whole match with its own detector value and KLF11 verdict — many more flipped maps.
cands = []
for method in REPAIR:
    for cls, ms in corr["classes"].items():
        for p in ms[method]["pairs_detail"]:
            d = p["repair"]["direct"]
            cands.append((cls, sample_of(p), d["orientation_consistency"], None, d["flipped"]))
            for a in p["repair"]["alternatives"]:
                cands.append((cls, sample_of(p), a["orientation_consistency"], a["sparse_orientation_consistency"],
                              a["flipped"]))
if cands:
    samples["repair candidates"] = cands

lines = []
emit = lines.append
result = {"grid": [GRID[0], GRID[-1], 0.01], "methods": {}}
emit("### The flip detector on every KLF11 pair of the 11 classes\n")
emit("Flagged: `orientation_consistency` < threshold; truth: KLF11 `flipped`. In-sample: pairs with both "
     "meshes among the first 10 of their class (the threshold is chosen there, best F1); out-of-sample: both "
     "among meshes 11-20; mixed: one of each (no choice made on them). *Repair candidates*: every "
     "alternative match the repair tries (paper+repair, partial+repair), with the direct ones.\n")
emit("| detector on | map | threshold | sample | pairs | flipped | flagged | flagged & flipped | precision | recall |")
emit("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
chosen = {}
for name, rows_all in samples.items():
    for key, label in ((2, "dense"), (3, "sparse")):
        if name == "repair candidates" and label == "sparse":
            continue
        by = {s: [(r[key], r[4]) for r in rows_all if r[1] == s] for s in ("in", "out", "mixed")}
        by["all"] = [(r[key], r[4]) for r in rows_all]
        t = choose(by["in"])
        chosen[(name, label)] = t
        entry = {"chosen_threshold": t}
        for threshold, tag in ((t, f"{t:.2f} (chosen in-sample)"), (0.5, "0.50 (fixed)")):
            for s in ("in", "out", "mixed", "all"):
                tp, fp, fn, tn = counts(by[s], threshold)
                p, r = pr(tp, fp, fn)
                entry.setdefault(f"{threshold:.2f}", {})[s] = {"pairs": len(by[s]), "flipped": tp + fn,
                                                               "flagged": tp + fp, "tp": tp, "precision": p,
                                                               "recall": r}
                emit(f"| {name} | {label} | {tag} | {s} | {len(by[s])} | {tp + fn} | {tp + fp} | {tp} | {fmt(p)} | {fmt(r)} |")
        result["methods"][f"{name} ({label})"] = entry
emit("")

emit("Per class, the default method (paper, dense map) at the threshold chosen in-sample "
     f"({chosen[('paper', 'dense')]:.2f}) — in-sample / out-of-sample pairs:\n")
emit("| class | pairs in / out | flipped in / out | flagged in / out | precision in / out | recall in / out |")
emit("| --- | --- | --- | --- | --- | --- |")
per_class = {}
for method in METHODS:
    t = chosen[(method, "dense")]
    for cls in corr["classes"]:
        cells = {}
        for s in ("in", "out"):
            rows = [(r[2], r[4]) for r in samples[method] if r[0] == cls and r[1] == s]
            tp, fp, fn, tn = counts(rows, t)
            cells[s] = (len(rows), tp + fn, tp + fp, *pr(tp, fp, fn))
        per_class.setdefault(method, {})[cls] = {s: dict(zip(("pairs", "flipped", "flagged", "precision", "recall"), v))
                                                 for s, v in cells.items()}
        if method == "paper":
            i, o = cells["in"], cells["out"]
            emit(f"| {cls} | {i[0]} / {o[0]} | {i[1]} / {o[1]} | {i[2]} / {o[2]} | {fmt(i[3])} / {fmt(o[3])} | "
                 f"{fmt(i[4])} / {fmt(o[4])} |")
result["per_class"] = per_class
emit("")

# Leave one class out: the threshold chosen on the other 10 classes' pairs (all of them), the
# left-out class's pairs flagged with it; pooled over the 11 left-out classes.
emit("Leave-one-class-out (threshold chosen by F1 on the other 10 classes' pairs, applied to the left-out "
     "class; counts pooled over the 11 left-out classes):\n")
emit("| detector on | thresholds chosen (min-max) | flipped | flagged | flagged & flipped | precision | recall |")
emit("| --- | --- | --- | --- | --- | --- | --- |")
result["loco"] = {}
for name, rows_all in samples.items():
    tot = [0, 0, 0]
    ts = []
    for cls in corr["classes"]:
        others = [(r[2], r[4]) for r in rows_all if r[0] != cls]
        mine = [(r[2], r[4]) for r in rows_all if r[0] == cls]
        t = choose(others)
        ts.append(t)
        tp, fp, fn, _ = counts(mine, t)
        tot[0] += tp; tot[1] += fp; tot[2] += fn
    p, r = pr(*tot)
    result["loco"][name] = {"thresholds": ts, "tp": tot[0], "fp": tot[1], "fn": tot[2], "precision": p, "recall": r}
    emit(f"| {name} (dense) | {min(ts):.2f}-{max(ts):.2f} | {tot[0] + tot[2]} | {tot[0] + tot[1]} | {tot[0]} | "
         f"{fmt(p)} | {fmt(r)} |")
emit("")

# The flipped maps' consistency, to see what the detector sees.
emit("The flipped maps (default method, paper): their `orientation_consistency` (dense):\n")
fl = [(cls, p["source"], p["target"], p.get("orientation_consistency"))
      for cls, ms in corr["classes"].items() for p in ms["paper"]["pairs_detail"] if p["flipped"]]
emit(", ".join(f"{c} {s} → {t} {fmt(v)}" for c, s, t, v in fl) if fl else "none")
emit("")
open(os.path.join(out, "flips_calibration.md"), "w").write("\n".join(lines) + "\n")
json.dump(result, open(os.path.join(out, "flips_calibration.json"), "w"), indent=1)

# The plot: precision and recall against the threshold, in-sample and out-of-sample, for the
# default method and for the repair candidates (the larger set), the chosen threshold marked.
series = []
with open(os.path.join(out, "flips_calibration.dat"), "w") as f:
    block = 0
    for name in [n for n in ("paper", "repair candidates") if n in samples]:
        for s in ("in", "out"):
            rows = [(r[2], r[4]) for r in samples[name] if r[1] == s]
            f.write(f"# {name} {s}\n")
            for t in GRID:
                p, r = pr(*counts(rows, t)[:3])
                f.write(f"{t} {p if finite(p) else 'NaN'} {r if finite(r) else 'NaN'}\n")
            f.write("\n\n")
            series.append((block, name, s))
            block += 1
# The project's plot style (docs/results_report.py): paper blue; the repair candidates, not a
# method, purple (red is partial+consensus there).
colour = {"paper": "#1f77b4", "repair candidates": "#9467bd"}
dat = os.path.join(out, "flips_calibration.dat")
with open(os.path.join(out, "flips_calibration.gp"), "w") as f:
    f.write("set terminal svg size 900,400 dynamic font 'sans,11'\n")
    f.write(f"set output '{os.path.join(out, 'flips_calibration.svg')}'\n")
    f.write("set title 'flip detector: precision and recall against the threshold (11 BIM classes)' noenhanced\n")
    f.write("set xlabel 'threshold on orientation_consistency (flagged below)' noenhanced\nset ylabel 'precision / recall'\n")
    f.write("set xrange [0:1]\nset yrange [0:1.02]\nset grid\n")
    f.write("set key outside right top vertical Left reverse noenhanced\n")
    t = chosen[("paper", "dense")]
    f.write(f"set arrow from {t},0 to {t},1.02 nohead lc rgb '#000000' dt 2\n")
    parts = []
    for block, name, s in series:
        dash = 1 if s == "in" else 2
        label = "pairs 1-10 (in-sample)" if s == "in" else "pairs 11-20 (out-of-sample)"
        parts.append(f"'{dat}' index {block} using 1:2 with lines lc rgb '{colour[name]}' lw 2 dt {dash} "
                     f"title '{name}: precision, {label}'")
        parts.append(f"'{dat}' index {block} using 1:3 with linespoints pt 7 ps 0.3 lc rgb '{colour[name]}' lw 1 "
                     f"dt {dash} title '{name}: recall, {label}'")
    parts.append(f"1/0 with lines lc rgb '#000000' dt 2 title 'paper: threshold chosen on pairs 1-10 ({t:.2f})'")
    f.write("plot " + ", \\\n     ".join(parts) + "\n")
print("\n".join(lines))
