"""The flip detector's calibration, the repair and the unseen sets (docs/flips.md, issue 22).

  python3 docs/flips_report.py docs/flips   # reads correspondence.json and flips.json there

correspondence.json: `srd eval correspondence` on all 11 BIM classes with the methods paper,
partial, paper+repair, partial+repair (and partial+consensus); flips.json: `srd eval flips`.
Writes docs/flips/tables.md (the tables docs/flips.md quotes) and the gnuplot scripts and data
of the plots (docs/make_flips.sh runs gnuplot). The detector's threshold is 0.5, its own midpoint,
not chosen on any data; the leave-one-class-out rows choose it on the other 10 classes instead.
"""
import json
import math
import os
import sys

out = sys.argv[1]
corr = json.load(open(os.path.join(out, "correspondence.json")))
flips_path = os.path.join(out, "flips.json")
flips = json.load(open(flips_path)) if os.path.exists(flips_path) else None
IN_SAMPLE = ("human", "hand", "armadillo")
THRESHOLD = 0.5
GRID = [round(0.05 * i, 2) for i in range(1, 20)]
lines = []
emit = lines.append


def finite(x):
    return x is not None and not (isinstance(x, float) and math.isnan(x))


def pairs_of(method, classes=None):
    """(class, pair) of one method's pairs over the classes."""
    for cls, methods in corr["classes"].items():
        if classes is not None and cls not in classes:
            continue
        if method in methods:
            for p in methods[method]["pairs_detail"]:
                yield cls, p


def detector_counts(rows, threshold):
    tp = fp = fn = tn = unmeasured = 0
    for c, flipped in rows:
        if not finite(c):
            unmeasured += 1
            flag = False
        else:
            flag = c < threshold
        tp += flag and flipped
        fp += flag and not flipped
        fn += (not flag) and flipped
        tn += (not flag) and not flipped
    return tp, fp, fn, tn, unmeasured


def pr(tp, fp, fn):
    precision = tp / (tp + fp) if tp + fp else float("nan")
    recall = tp / (tp + fn) if tp + fn else float("nan")
    return precision, recall


def f1(tp, fp, fn):
    return 2 * tp / (2 * tp + fp + fn) if tp else 0.0


def fmt(x):
    return "–" if not finite(x) else f"{x:.3f}"


classes = list(corr["classes"].keys())
base_methods = [m for m in ("paper", "partial", "partial+consensus") if m in corr["classes"][classes[0]]]

# ---- 1. The detector on every pair of every class.
emit("### The detector on every KLF11 pair (threshold 0.5, not tuned)\n")
emit("A pair is flagged when `orientation_consistency` < 0.5; flipped is the KLF11 ground truth "
     "(the images nearer the symmetric labels). Dense = the match's dense map (`srd match --dense`), "
     "sparse = its sparse map alone (a match without `--dense`, the Match RPC's default).\n")
emit("| method | map | pairs | flipped | flagged | flagged & flipped | precision | recall | not measured |")
emit("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
detector_rows = {}
for method in base_methods:
    for key, label in (("orientation_consistency", "dense"), ("sparse_orientation_consistency", "sparse")):
        rows = [(p.get(key), p["flipped"]) for _, p in pairs_of(method)]
        detector_rows[(method, label)] = rows
        tp, fp, fn, tn, un = detector_counts(rows, THRESHOLD)
        precision, recall = pr(tp, fp, fn)
        emit(f"| {method} | {label} | {len(rows)} | {tp + fn} | {tp + fp} | {tp} | {fmt(precision)} | {fmt(recall)} | {un} |")
emit("")

emit("Per class (paper, dense map, threshold 0.5):\n")
emit("| class | sample | pairs | flipped | flagged | flagged & flipped | precision | recall |")
emit("| --- | --- | --- | --- | --- | --- | --- | --- |")
for cls in classes:
    rows = [(p.get("orientation_consistency"), p["flipped"]) for _, p in pairs_of("paper", [cls])]
    tp, fp, fn, tn, un = detector_counts(rows, THRESHOLD)
    precision, recall = pr(tp, fp, fn)
    sample = "in" if cls in IN_SAMPLE else "out"
    emit(f"| {cls} | {sample} | {len(rows)} | {tp + fn} | {tp + fp} | {tp} | {fmt(precision)} | {fmt(recall)} |")
emit("")

# Leave one class out: the threshold that maximises F1 on the other 10 classes, on the left-out one.
emit("### Leave-one-class-out: the detector's threshold chosen on the other 10 classes\n")
emit("| left-out class | method | threshold (chosen on the other 10) | flipped | flagged & flipped | flagged | in-sample F1 at it | left-out precision | left-out recall |")
emit("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
loco_totals = {}
for method in base_methods:
    total = [0, 0, 0]
    for cls in classes:
        others = [(p.get("orientation_consistency"), p["flipped"]) for c, p in pairs_of(method) if c != cls]
        mine = [(p.get("orientation_consistency"), p["flipped"]) for _, p in pairs_of(method, [cls])]
        best = max(GRID, key=lambda t: (f1(*detector_counts(others, t)[:3]), -abs(t - 0.5)))
        tp, fp, fn, _, _ = detector_counts(mine, best)
        total[0] += tp; total[1] += fp; total[2] += fn
        precision, recall = pr(tp, fp, fn)
        emit(f"| {cls} | {method} | {best:.2f} | {tp + fn} | {tp} | {tp + fp} | "
             f"{f1(*detector_counts(others, best)[:3]):.3f} | {fmt(precision)} | {fmt(recall)} |")
    loco_totals[method] = total
emit("")
for method, (tp, fp, fn) in loco_totals.items():
    precision, recall = pr(tp, fp, fn)
    emit(f"- {method}, every left-out class pooled: precision {fmt(precision)}, recall {fmt(recall)} "
         f"({tp} of {tp + fn} flips flagged, {fp} false alarms).")
emit("")


# ---- 2. The repair.
def choose(direct, alternatives, threshold):
    """core/flip_repair.cpp's choose_repair."""
    if not (finite(direct) and direct < threshold):
        return -1
    best = -1
    for i, a in enumerate(alternatives):
        c = a["orientation_consistency"]
        if finite(c) and (best < 0 or c > alternatives[best]["orientation_consistency"]):
            best = i
    if best < 0 or not alternatives[best]["orientation_consistency"] > direct or \
            alternatives[best]["orientation_consistency"] < threshold:
        return -1
    return best


emit("### The repair (threshold 0.5): what it fixes and breaks\n")
emit("Fixed: flipped before, not after; broke: not flipped before, flipped after. Within 0.25: the "
     "KLF11 fraction of labelled points, before → after.\n")
emit("| class | sample | method | pairs | flagged | flipped before | flipped after | fixed | broke | within 0.25 before → after |")
emit("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
repair_totals = {}
for method in [m for m in ("paper+repair", "partial+repair", "partial+consensus+repair") if m in corr["classes"][classes[0]]]:
    base = method.replace("+repair", "")
    totals = [0, 0, 0, 0, 0, 0]
    for cls in classes:
        ps = [p for _, p in pairs_of(method, [cls])]
        flagged = sum(p["repair"]["flagged"] for p in ps)
        before = sum(p["repair"]["direct"]["flipped"] for p in ps)
        after = sum(p["flipped"] for p in ps)
        fixed = sum(p["repair"]["direct"]["flipped"] and not p["flipped"] for p in ps)
        broke = sum((not p["repair"]["direct"]["flipped"]) and p["flipped"] for p in ps)
        w0 = corr["classes"][cls][base]["within_0.25"] if base in corr["classes"][cls] else float("nan")
        w1 = corr["classes"][cls][method]["within_0.25"]
        for i, v in enumerate((len(ps), flagged, before, after, fixed, broke)):
            totals[i] += v
        sample = "in" if cls in IN_SAMPLE else "out"
        emit(f"| {cls} | {sample} | {method} | {len(ps)} | {flagged} | {before} | {after} | {fixed} | {broke} | {fmt(w0)} → {fmt(w1)} |")
    repair_totals[method] = totals
    emit(f"| all | | {method} | {totals[0]} | {totals[1]} | {totals[2]} | {totals[3]} | {totals[4]} | {totals[5]} | |")
emit("")


def half(mesh):
    return "in" if (mesh - 1) % 20 < 10 else "out"


def pair_sample(p):
    a, b = half(p["source"]), half(p["target"])
    return a if a == b else "mixed"


# The same repair by pair sample (docs/design.md §4.3: in-sample = both meshes among 1-10 of their
# class, out-of-sample = both among 11-20), replayed from the candidates at 0.5 and at the threshold
# docs/flips_calibration.py chose on the in-sample pairs (when its JSON is there).
calibration_path = os.path.join("docs", "results", "flips_calibration.json")
calibration = json.load(open(calibration_path)) if os.path.exists(calibration_path) else None
emit("By pair sample (in: both meshes among 1-10 of their class; out: both among 11-20; mixed: one of "
     "each), pooled over the 11 classes, at 0.5 and at the detector's threshold chosen on the in-sample "
     "pairs (docs/results/flips_calibration.md):\n")
emit("| method | threshold | pair sample | pairs | flagged | flipped before | flipped after | fixed | broke |")
emit("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
for method in [m for m in ("paper+repair", "partial+repair") if m in corr["classes"][classes[0]]]:
    thresholds = [(THRESHOLD, "0.50 (fixed)")]
    entry = (calibration or {}).get("methods", {}).get(f"{method.replace('+repair', '')} (dense)")
    if entry and abs(entry["chosen_threshold"] - THRESHOLD) > 1e-9:
        thresholds.append((entry["chosen_threshold"], f"{entry['chosen_threshold']:.2f} (chosen in-sample)"))
    for t, label in thresholds:
        for s in ("in", "out", "mixed"):
            ps = [p for _, p in pairs_of(method) if pair_sample(p) == s]
            n = [0, 0, 0, 0, 0]  # flagged, before, after, fixed, broke
            for p in ps:
                d = p["repair"]["direct"]
                k = choose(d["orientation_consistency"], p["repair"]["alternatives"], t)
                after = d["flipped"] if k < 0 else p["repair"]["alternatives"][k]["flipped"]
                n[0] += finite(d["orientation_consistency"]) and d["orientation_consistency"] < t
                n[1] += d["flipped"]
                n[2] += after
                n[3] += d["flipped"] and not after
                n[4] += (not d["flipped"]) and after
            emit(f"| {method} | {label} | {s} | {len(ps)} | {' | '.join(str(int(v)) for v in n)} |")
# The replay at 0.5 must give the repair's own verdicts (core/flip_repair.cpp's choose_repair).
replayed = [(p["repair"]["alternatives"][k]["flipped"] if k >= 0 else p["repair"]["direct"]["flipped"]) == p["flipped"]
            for m in ("paper+repair", "partial+repair") if m in corr["classes"][classes[0]]
            for _, p in pairs_of(m)
            for k in [choose(p["repair"]["direct"]["orientation_consistency"], p["repair"]["alternatives"], THRESHOLD)]]
emit(f"\n(The replay at 0.5 gives the repair's own flipped verdict on {sum(replayed)} of {len(replayed)} pairs.)")
emit("")

# Leave one class out for the repair: the threshold chosen (fewest flipped pairs after the repair)
# on the other 10 classes.
emit("### Leave-one-class-out: the repair's threshold chosen on the other 10 classes\n")
emit("| method | left-out flipped before | left-out flipped after (LOCO threshold) | after (0.5) | thresholds chosen |")
emit("| --- | --- | --- | --- | --- |")
for method in [m for m in ("paper+repair", "partial+repair") if m in corr["classes"][classes[0]]]:
    before = after = after_half = 0
    chosen = []
    def flipped_after(ps, t):
        n = 0
        for p in ps:
            k = choose(p["repair"]["direct"]["orientation_consistency"], p["repair"]["alternatives"], t)
            n += p["repair"]["direct"]["flipped"] if k < 0 else p["repair"]["alternatives"][k]["flipped"]
        return n
    for cls in classes:
        others = [p for c, p in pairs_of(method) if c != cls]
        mine = [p for _, p in pairs_of(method, [cls])]
        t = min(GRID, key=lambda t: (flipped_after(others, t), abs(t - 0.5)))
        chosen.append(t)
        before += sum(p["repair"]["direct"]["flipped"] for p in mine)
        after += flipped_after(mine, t)
        after_half += flipped_after(mine, 0.5)
    emit(f"| {method} | {before} | {after} | {after_half} | {', '.join(f'{t:.2f}' for t in chosen)} |")
emit("")

# ---- 3. The unseen sets.
if flips:
    emit("### The unseen sets (`srd eval flips`)\n")
    emit("| set | method | pairs | flipped | mean error | flagged (< 0.5) | flagged & flipped | repair fixed / broke |")
    emit("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, s in flips["sets"].items():
        for method, m in s["methods"].items():
            fb = f"{m['repair_fixed']} / {m['repair_broke']}" if "repair" in method else ""
            emit(f"| {name} | {method} | {m['pairs']} | {m['flipped_pairs']} | {m['mean_error']:.4f} | {m['flagged']} | "
                 f"{m['flagged_and_flipped']} | {fb} |")
    emit("")
    emit("Flipped pairs of the default method (paper):\n")
    for name, s in flips["sets"].items():
        bad = [f"{p['source']} → {p['target']} ({fmt(p['orientation_consistency'])})"
               for p in s["methods"].get("paper", {}).get("pairs_detail", []) if p["flipped"]]
        emit(f"- {name}: {', '.join(bad) if bad else 'none'}")
    emit("")

open(os.path.join(out, "tables.md"), "w").write("\n".join(lines) + "\n")

# ---- The plot: every pair's orientation_consistency (paper, dense), flipped pairs in red.
with open(os.path.join(out, "detector.dat"), "w") as f:
    x = 0
    tics = []
    for cls in classes:
        start = x
        for _, p in pairs_of("paper", [cls]):
            c = p.get("orientation_consistency")
            f.write(f"{x} {c if finite(c) else 'NaN'} {1 if p['flipped'] else 0}\n")
            x += 1
        tics.append((cls, (start + x - 1) / 2))
        x += 3
with open(os.path.join(out, "detector.gp"), "w") as f:
    f.write("set terminal svg size 900,400 dynamic font 'sans,11'\n")
    f.write(f"set output '{os.path.join(out, 'detector.svg')}'\n")
    f.write("set title 'orientation_consistency of every KLF11 pair (paper, dense map): flipped pairs in red' noenhanced\n")
    f.write("set ylabel 'orientation_consistency'\nset yrange [0:1]\nset grid ytics\n")
    f.write("set xtics (" + ", ".join(f"'{c}' {t}" for c, t in tics) + ") rotate by -30 noenhanced\n")
    f.write("set key outside right top vertical Left reverse noenhanced\n")
    f.write(f"plot '{os.path.join(out, 'detector.dat')}' using 1:($3 == 0 ? $2 : 1/0) with points pt 7 ps 0.6 lc rgb '#1f77b4' title 'not flipped', \\\n")
    f.write(f"     '{os.path.join(out, 'detector.dat')}' using 1:($3 == 1 ? $2 : 1/0) with points pt 9 ps 0.9 lc rgb '#d62728' title 'flipped (KLF11)', \\\n")
    f.write(f"     0.5 with lines lc rgb '#000000' dt 2 title 'threshold 0.5'\n")
print("\n".join(lines))
