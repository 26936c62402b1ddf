"""Leave-one-class-out for the parameters tuned on SHREC'07 (issue 22, docs/flips.md).

  python3 docs/loco_report.py docs/results/loco_grid.json docs/flips/correspondence.json docs/results

loco_grid.json: `srd eval loco` (the partial search's w, λ, u and the SRD metric, one value at a time
around the defaults, every BIM pair of the 11 classes); correspondence.json: `srd eval
correspondence` with partial and partial+consensus (each pair's consensus supports and the
best-supported composition's errors, `consensus_candidate`, so every margin can be replayed: the
composition replaces the direct assignment when support ≥ margin × direct_support).

For each parameter and each class: the value with the best within-0.25 fraction (KLF11, pooled over
the labelled points) on the other 10 classes (ties: fewer flipped pairs, then the nearest the
default), and the left-out class's figures at that value beside the shipped default's (chosen on
human, hand and armadillo: in-sample for those three, out-of-sample for the other eight) and beside
the value the same rule picks on all 11 classes (in-sample everywhere). Writes RESULTS/loco.md and
RESULTS/loco.json.
"""
import json
import math
import os
import sys

grid = json.load(open(sys.argv[1])) if sys.argv[1] != "-" else None
corr = json.load(open(sys.argv[2])) if len(sys.argv) > 2 and os.path.exists(sys.argv[2]) else None
out = sys.argv[3]
SHIPPED_SAMPLE = ("human", "hand", "armadillo")


def fmt(x):
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.3f}"


class Family:
    """One parameter: values; per value and class the pairs' (errors, flipped)."""

    def __init__(self, name, default, values, per_value):
        self.name, self.default, self.values, self.per_value = name, default, values, per_value
        self.classes = list(next(iter(per_value.values())).keys())

    def stats(self, value, classes):
        errors, flipped = [], 0
        for c in classes:
            for e, f in self.per_value[value][c]:
                errors.extend(e)
                flipped += f
        within = sum(x <= 0.25 for x in errors) / len(errors) if errors else float("nan")
        return within, flipped

    def choose(self, classes):
        def key(v):
            within, flipped = self.stats(v, classes)
            near = abs(v - self.default) if isinstance(v, (int, float)) else (v != self.default)
            return (round(within, 9), -flipped, -near)
        return max(self.values, key=key)


families = []
if grid:
    pairs = grid["pairs"]
    rows = grid["rows"]

    def per_class(row):
        d = {}
        for p, r in zip(pairs, row["pairs"]):
            d.setdefault(p["class"], []).append((r["errors"], r["flipped"]))
        return d

    defaults = {r["method"]: r for r in rows if r["parameter"] == "default"}
    part = defaults["partial"]
    for param, default in (("distortion_weight", part["distortion_weight"]), ("unmatched_cost", part["unmatched_cost"]),
                           ("hks_weight", part["hks_weight"])):
        per_value = {default: per_class(part)}
        for r in rows:
            if r["method"] == "partial" and r["parameter"] == param:
                per_value[r["value"]] = per_class(r)
        families.append(Family(f"partial: {param}", default, sorted(per_value), per_value))
    for method, d in defaults.items():
        per_value = {d["metric"]: per_class(d)}
        for r in rows:
            if r["method"] == method and r["parameter"] == "metric":
                per_value[r["metric"]] = per_class(r)
        if len(per_value) > 1:
            families.append(Family(f"{method}: SRD metric", d["metric"], list(per_value), per_value))

margin_check = None
if corr and "partial+consensus" in next(iter(corr["classes"].values())):
    margins = [round(1.0 + 0.05 * i, 2) for i in range(21)] + [float("inf")]
    per_value = {m: {} for m in margins}
    agree = total = 0
    for cls, ms in corr["classes"].items():
        for d, c in zip(ms["partial"]["pairs_detail"], ms["partial+consensus"]["pairs_detail"]):
            assert (d["source"], d["target"]) == (c["source"], c["target"])
            cand = c.get("consensus_candidate")
            for m in margins:
                take = cand is not None and c["consensus_support"] >= m * c["direct_support"]
                per_value[m].setdefault(cls, []).append(
                    (cand["errors"], cand["flipped"]) if take else (d["errors"], d["flipped"]))
            # Replay check: at 1.35 the replay must give the partial+consensus row's own errors.
            take = cand is not None and c["consensus_support"] >= 1.35 * c["direct_support"]
            replay = cand["errors"] if take else d["errors"]
            agree += all(abs(a - b) < 1e-12 for a, b in zip(replay, c["errors"]))
            total += 1
    margin_check = (agree, total)
    families.append(Family("consensus margin (partial+consensus; inf = partial alone)", 1.35, margins, per_value))

lines = []
emit = lines.append
result = {}
emit("### Leave-one-class-out: each tuned parameter chosen on the other 10 classes\n")
emit("Within 0.25 (KLF11 fraction of labelled points) and flipped pairs of the left-out class: at the value "
     "chosen on the other 10 classes (LOCO, out-of-sample for that class), at the shipped default (chosen on "
     "human, hand and armadillo: in-sample for those, out-of-sample for the others) and at the value the same "
     "rule picks on all 11 classes (in-sample). No ZoomOut, the default method's other options.\n")
if margin_check:
    emit(f"(The margin replay reproduces the partial+consensus row's errors on {margin_check[0]} of "
         f"{margin_check[1]} pairs at 1.35.)\n")
for fam in families:
    all_choice = fam.choose(fam.classes)
    emit(f"**{fam.name}** — values {', '.join(str(v) for v in fam.values)}; default {fam.default}; "
         f"chosen on all 11: {all_choice}\n")
    emit("| left-out class | chosen on the other 10 | LOCO ≤ 0.25 | LOCO flipped | default ≤ 0.25 | default flipped | "
         "all-11 ≤ 0.25 | all-11 flipped |")
    emit("| --- | --- | --- | --- | --- | --- | --- | --- |")
    fam_result = {"default": fam.default, "values": [str(v) for v in fam.values], "chosen_on_all": str(all_choice),
                  "classes": {}}
    pooled = {"loco": [[], 0], "default": [[], 0], "all": [[], 0]}
    for cls in fam.classes:
        others = [c for c in fam.classes if c != cls]
        v = fam.choose(others)
        lw, lf = fam.stats(v, [cls])
        dw, df = fam.stats(fam.default, [cls])
        aw, af = fam.stats(all_choice, [cls])
        for tag, value in (("loco", v), ("default", fam.default), ("all", all_choice)):
            for e, f in fam.per_value[value][cls]:
                pooled[tag][0].extend(e)
                pooled[tag][1] += f
        sample = " (in-sample default)" if cls in SHIPPED_SAMPLE else ""
        emit(f"| {cls}{sample} | {v} | {fmt(lw)} | {lf} | {fmt(dw)} | {df} | {fmt(aw)} | {af} |")
        fam_result["classes"][cls] = {"chosen": str(v), "loco_within_0.25": lw, "loco_flipped": lf,
                                      "default_within_0.25": dw, "default_flipped": df,
                                      "all11_within_0.25": aw, "all11_flipped": af}
    summ = {k: (sum(x <= 0.25 for x in e) / len(e), f) for k, (e, f) in pooled.items()}
    emit(f"| **all 11 pooled** | | {fmt(summ['loco'][0])} | {summ['loco'][1]} | {fmt(summ['default'][0])} | "
         f"{summ['default'][1]} | {fmt(summ['all'][0])} | {summ['all'][1]} |")
    fam_result["pooled"] = {k: {"within_0.25": w, "flipped": f} for k, (w, f) in summ.items()}
    result[fam.name] = fam_result
    emit("")
open(os.path.join(out, "loco.md"), "w").write("\n".join(lines) + "\n")
json.dump(result, open(os.path.join(out, "loco.json"), "w"), indent=1)
print("\n".join(lines))
