"""Assembles docs/results.md from the eval JSON (docs/make_results.sh); writes gnuplot scripts."""
import json
import os
import sys

out = sys.argv[1]
perm = json.load(open(os.path.join(out, "permutation.json")))
corr = json.load(open(os.path.join(out, "correspondence.json")))
read = lambda name: open(os.path.join(out, name)).read().strip()

# Gnuplot, one style per method family so a curve reads the same in every plot: BIM always black
# and thickest; each SRD assignment method its own colour (paper blue, exhaustive green, partial
# orange, partial+consensus red); +zoomout dashed, :any dotted. Legends sit outside the data.
FAMILY_COLOUR = {"paper": "#1f77b4", "exhaustive": "#2ca02c", "partial": "#ff7f0e",
                 "partial+consensus": "#d62728"}
IN_SAMPLE = ("human", "hand", "armadillo")  # every tuned parameter was chosen looking at these


def curve_style(method):
    if method == "bim":
        return "lc rgb '#000000' lw 3 dt 1", "BIM (its files)"
    family = method.split(":")[0]
    zoomout = family.endswith("+zoomout")
    family = family.replace("+zoomout", "")
    dash = 3 if ":any" in method else (2 if zoomout else 1)
    return f"lc rgb '{FAMILY_COLOUR.get(family, '#7f7f7f')}' lw 2 dt {dash}", f"SRD {method}"


def best_method(methods):
    srd = {m: v["within_0.25"] for m, v in methods.items() if m != "bim"}
    return max(srd, key=lambda m: (srd[m], m == "paper"))


def write_plot(name, title, series, xlabel, ylabel, xrange, logx=False):
    """One gnuplot script -> docs/results/NAME.svg (make_results.sh converts each SVG to PNG)."""
    with open(os.path.join(out, f"{name}.gp"), "w") as f:
        f.write("set terminal svg size 760,400 dynamic font 'sans,11'\n")
        f.write(f"set output '{os.path.join(out, name + '.svg')}'\n")
        f.write(f"set title '{title}' noenhanced\nset xlabel '{xlabel}'\nset ylabel '{ylabel}'\n")
        f.write(f"set xrange [{xrange}]\nset yrange [0:1]\nset grid\n")
        f.write("set key outside right top vertical Left reverse noenhanced\n")
        if logx:
            f.write("set logscale x\nset xtics (1, 2, 5, 10)\n")
        f.write("plot " + ", \\\n     ".join(series) + "\n")


def klf11_series(cls, names):
    rows = []
    for method in names:
        style, label = curve_style(method)
        dat = os.path.join(out, f"klf11_{cls}_{method}.dat")
        rows.append(f"'{dat}' using 1:2 with lines {style} title '{label}'")
    return rows


# KLF11 (the paper's Figure 7): per class a headline plot (the paper's method, the best SRD
# method, BIM) and the full set beside it.
for cls, methods in corr["classes"].items():
    for method, summary in methods.items():
        with open(os.path.join(out, f"klf11_{cls}_{method}.dat"), "w") as f:
            for x, y in zip(summary["curve"]["x"], summary["curve"]["fraction"]):
                f.write(f"{x} {y}\n")
    sample = "in-sample" if cls in IN_SAMPLE else "out-of-sample"
    headline = [m for m in dict.fromkeys(["paper", best_method(methods), "bim"]) if m in methods]
    axes = ("geodesic error (area-1 units)", "fraction of labelled points", "0:0.25")
    write_plot(f"klf11_{cls}_headline", f"KLF11, {cls} ({sample}): paper, best, BIM",
               klf11_series(cls, headline), *axes)
    ordered = [m for m in methods if m != "bim"] + ["bim"]
    write_plot(f"klf11_{cls}", f"KLF11, {cls} ({sample}): every method", klf11_series(cls, ordered), *axes)

# The permutation test (the paper's Figure 5): the cumulative distribution of the identity's rank
# among the 120 permutations, SRD against ICD and GDD, per class and group.
RANKS = [("rank1", 1), ("rank_le2", 2), ("rank_le5", 5), ("rank_le10", 10)]
DESCRIPTOR_STYLE = {perm["primary_srd"]: ("lc rgb '#d62728' lw 3 dt 1", f"SRD ({perm['primary_srd']})"),
                    "srd_mirror": ("lc rgb '#ff7f0e' lw 2 dt 2", "SRD, mirrored target"),
                    "icd": ("lc rgb '#1f77b4' lw 2 dt 1", "ICD"), "gdd": ("lc rgb '#2ca02c' lw 2 dt 1", "GDD")}
permutation_plots = []
for cls, entry in perm["classes"].items():
    for group, by_method in entry["groups"].items():
        rows = []
        for method, (style, label) in DESCRIPTOR_STYLE.items():
            if method not in by_method:
                continue
            dat = os.path.join(out, f"permutation_{cls}_{group}_{method}.dat")
            with open(dat, "w") as f:
                for key, rank in RANKS:
                    f.write(f"{rank} {by_method[method][key]}\n")
            rows.append(f"'{dat}' using 1:2 with linespoints {style} pt 7 ps 0.6 title '{label}'")
        name = f"permutation_{cls}_{group}"
        write_plot(name, f"Permutation test, {cls} ({group.replace('_', ' ')})", rows,
                   "rank of the identity (among 120)", "fraction of pairs with rank <= x", "0.9:11", logx=True)
        permutation_plots.append(name)
klf11_figures = "| class | headline | every method |\n| --- | --- | --- |\n" + "\n".join(
    f"| {c} | ![KLF11 {c}, headline](results/klf11_{c}_headline.svg) | ![KLF11 {c}](results/klf11_{c}.svg) |"
    for c in corr["classes"])
permutation_figures = "\n".join(f"![{n}](results/{n}.svg)" for n in permutation_plots)

primary = perm["primary_srd"]
def rank1(cls, group, method):
    return perm["classes"][cls]["groups"][group][method]["rank1"]

rows = []
def target(name, value, goal, met):
    rows.append(f"| {name} | {value} | {goal} | {'met' if met else 'NOT met'} |")

h = rank1("human", "all", primary)
target("permutation: human identity first, SRD", f"{h:.3f}", "≥ 0.97 (paper > 0.90)", h >= 0.97)
hs = rank1("hand", "same_chirality", primary)
target("permutation: same-chirality hands first, SRD", f"{hs:.3f}", "≥ 0.90 (paper > 0.70)", hs >= 0.90)
for cls in perm["classes"]:
    groups = ["same_chirality", "mixed_chirality"] if cls == "hand" else ["all"]
    for g in groups:
        s, i, d = (rank1(cls, g, m) for m in (primary, "icd", "gdd"))
        target(f"permutation: SRD ahead of ICD and GDD, {cls} {g}", f"{s:.3f} / {i:.3f} / {d:.3f}",
               "SRD > ICD, GDD", s > i and s > d)
for cls in ("human", "armadillo"):
    if cls in corr["classes"]:
        for method in ("paper", "exhaustive", "partial", "partial+consensus", "paper+zoomout", "exhaustive+zoomout",
                       "partial+zoomout", "partial+consensus+zoomout"):
            if method not in corr["classes"][cls]:
                continue
            v = corr["classes"][cls][method]["within_0.25"]
            target(f"KLF11: {cls} within 0.25, {method}", f"{v:.3f}", "≥ 0.95 (BIM "
                   f"{corr['classes'][cls]['bim']['within_0.25']:.3f})", v >= 0.95)
if "human" in corr["classes"]:
    for method in ("paper", "exhaustive", "partial", "partial+consensus", "partial+consensus+zoomout"):
        if method not in corr["classes"]["human"]:
            continue
        f = corr["classes"]["human"][method]["flipped_pairs"]
        target(f"KLF11: flipped human pairs, {method}", str(f), "0 (BIM 3 of 18)", f == 0)

# The one-screen summary that opens results.md: each measure, in-sample (the classes every tuned
# parameter was chosen on) apart from out-of-sample (the 8 others, not looked at to choose them).
def klf11(cls, method, key="within_0.25"):
    return corr["classes"].get(cls, {}).get(method, {}).get(key)


def table_starting(path, header):
    """The markdown table of `path` whose header row starts with `header` (empty when absent)."""
    if not os.path.exists(path):
        return ""
    lines, started = [], False
    for line in open(path):
        if line.startswith(header):
            started = True
        if started and line.startswith("|"):
            lines.append(line.rstrip("\n"))
        elif started:
            break
    return "\n".join(lines)


def retrieval_rows():
    """Summary rows from `srd eval retrieval`'s table in docs/retrieval.md: srd's Retrieve and
    ShapeDNA, queries 1-10 (in-sample) and 11-20 (out-of-sample), beside issue 16's targets."""
    table = table_starting("docs/retrieval.md", "| method | queries |")
    if not table:
        return []
    lines = table.split("\n")
    head = [c.strip() for c in lines[0].strip("|").split("|")]
    rows = {}
    for line in lines[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0]] = dict(zip(head, cells))
    out = []
    for name, label in (("srd_retrieve", "srd Retrieve"), ("shapedna_log", "ShapeDNA (log λ)")):
        if name not in rows:
            continue
        r = rows[name]
        ins = " / ".join(r[f"{m} 1-10"] for m in ("NN", "FT", "ST", "DCG"))
        outs = " / ".join(r[f"{m} 11-20"] for m in ("NN", "FT", "ST", "DCG"))
        goal = " (targets 0.97 / 0.80 / 0.90 / 0.94)" if name == "srd_retrieve" else ""
        out.append(f"| retrieval NN / FT / ST / DCG, {label}{goal}; queries 1-10 / 11-20 | {ins} | {outs} |")
    return out


def summary_rows():
    out_classes = [c for c in corr["classes"] if c not in IN_SAMPLE]
    rows = []
    for method in ("paper", "partial", "partial+consensus"):
        ins = " / ".join(f"{klf11(c, method):.3f}" for c in IN_SAMPLE if klf11(c, method) is not None)
        if out_classes:
            ours = [klf11(c, method) for c in out_classes]
            bims = [klf11(c, "bim") for c in out_classes]
            ahead = sum(o > b for o, b in zip(ours, bims))
            outs = (f"mean {sum(ours) / len(ours):.3f} (BIM {sum(bims) / len(bims):.3f}); "
                    f"ahead of BIM on {ahead} of {len(out_classes)}")
        else:
            outs = "(not run: EXTRA=1)"
        rows.append(f"| KLF11 within 0.25, SRD {method} | {ins} | {outs} |")
    bim_in = " / ".join(f"{klf11(c, 'bim'):.3f}" for c in IN_SAMPLE if klf11(c, "bim") is not None)
    rows.append(f"| KLF11 within 0.25, BIM (its files) | {bim_in} | |")
    for method in ("paper", "partial+consensus", "bim"):
        ins = " / ".join(str(klf11(c, method, "flipped_pairs")) for c in IN_SAMPLE if c in corr["classes"])
        outs = sum(klf11(c, method, "flipped_pairs") for c in out_classes) if out_classes else ""
        label = "BIM" if method == "bim" else f"SRD {method}"
        rows.append(f"| flipped pairs, {label} | {ins} | {outs} in all |")
    perm_in = " / ".join(f"{rank1(c, g, primary):.3f}" for c, g in
                         (("human", "all"), ("hand", "same_chirality"), ("armadillo", "all")))
    rows.append(f"| permutation test, identity first (SRD; hands of the same chirality) | {perm_in} | "
                "(run on these three classes only) |")
    return rows


# Issue 22 (docs/flips.md): the flip detector's calibration (docs/results/flips_calibration.json,
# docs/make_flips.sh), the unseen sets (docs/flips/flips.json) and the 18 BIM human pairs. Absent
# files give no rows.
def load_json(path):
    return json.load(open(path)) if os.path.exists(path) else None


calibration = load_json(os.path.join(out, "flips_calibration.json"))
unseen = load_json("docs/flips/flips.json")
flips_corr = load_json("docs/flips/correspondence.json")


def detector_cells(name):
    """(threshold, in-sample 'P / R', out-of-sample 'P / R', met) of one calibration set at the
    threshold chosen on the in-sample pairs (both meshes among 1-10 of their class)."""
    entry = calibration["methods"][name]
    t = entry["chosen_threshold"]
    at = entry[f"{t:.2f}"]
    cell = lambda s: f"{fmt3(at[s]['precision'])} / {fmt3(at[s]['recall'])} ({at[s]['flipped']} flipped of {at[s]['pairs']})"
    ok = lambda s: all(isinstance(at[s][k], (int, float)) and at[s][k] == at[s][k] and at[s][k] >= 0.9
                       for k in ("precision", "recall"))
    return t, cell("in"), cell("out"), ok("in"), ok("out")


def fmt3(x):
    return "–" if x is None or x != x else f"{x:.3f}"


issue22_rows, issue22_summary = [], []
def target22(name, value, goal, met):
    issue22_rows.append(f"| {name} | {value} | {goal} | {'met' if met else 'NOT met'} |")


if calibration:
    for name, label in (("paper (dense)", "the default method's matches (paper, dense map)"),
                        ("repair candidates (dense)", "every match the repair tries (paper+repair, partial+repair)")):
        if name not in calibration["methods"]:
            continue
        t, ins, outs, ok_in, ok_out = detector_cells(name)
        issue22_summary.append(f"| flip detector precision / recall on {label}, threshold {t:.2f} chosen on the "
                               f"pairs of meshes 1-10 (target ≥ 0.9); pairs 1-10 / 11-20 | {ins} | {outs} |")
        target22(f"flip detector ≥ 0.9, {label}: pairs of meshes 1-10 (in-sample, threshold {t:.2f} chosen there)",
                 ins, "precision and recall ≥ 0.9", ok_in)
        target22(f"flip detector ≥ 0.9, {label}: pairs of meshes 11-20 (out-of-sample)", outs,
                 "precision and recall ≥ 0.9", ok_out)
    loco = calibration.get("loco", {}).get("paper")
    if loco:
        ok = all(loco[k] is not None and loco[k] == loco[k] and loco[k] >= 0.9 for k in ("precision", "recall"))
        target22("flip detector ≥ 0.9, paper (dense): each class at the threshold chosen on the other 10 (LOCO, pooled)",
                 f"{fmt3(loco['precision'])} / {fmt3(loco['recall'])} ({loco['tp'] + loco['fn']} flipped)",
                 "precision and recall ≥ 0.9", ok)
else:
    target22("flip detector precision and recall on all classes' KLF11 pairs",
             "not measured (docs/results/flips_calibration.json absent: docs/flips.md)", "≥ 0.9", False)
    issue22_summary.append("| flip detector precision / recall on the KLF11 pairs of the 11 classes (target ≥ 0.9) "
                           "| not measured (docs/flips.md) | not measured |")
if unseen:
    cells = []
    for set_name, entry in unseen["sets"].items():
        m = entry["methods"].get("paper")
        if m:
            cells.append(f"{set_name} {m['flipped_pairs']} of {m['pairs']}")
            target22(f"flipped pairs on the unseen set {set_name}, default method (paper; out-of-sample)",
                     f"{m['flipped_pairs']} of {m['pairs']}", "0", m["flipped_pairs"] == 0)
    issue22_summary.append(f"| flipped pairs on the unseen sets, default method (target 0; nothing was tuned on them) "
                           f"| | {'; '.join(cells)} |")
for label, source in (("docs/results/correspondence.json", corr), ("docs/flips/correspondence.json", flips_corr)):
    human = (source or {}).get("classes", {}).get("human", {})
    for method in ("paper", "paper+repair"):
        if method in human:
            right = human[method]["pairs"] - human[method]["flipped_pairs"]
            target22(f"BIM human pairs on the correct side, {method} ({label}; human is in-sample)",
                     f"{right} of {human[method]['pairs']}", "18 of 18", right == human[method]["pairs"])
            if method == "paper" and source is corr:
                issue22_summary.append(f"| BIM human pairs on the correct side, default method (target 18 of 18) "
                                       f"| {right} of {human[method]['pairs']} | |")

met = sum(r.endswith("| met |") for r in rows)
summary = f"""## Summary

In-sample: human / hand / armadillo, the classes every tuned parameter (the gradient weight, χ²,
the HKS time, the partial-search weights, the consensus margin) was chosen on. Out-of-sample: the
other BIM classes, which were not looked at to choose them. Targets of issue 4: {met} of
{len(rows)} rows met (one row per method, below).

| measure | in-sample (human / hand / armadillo) | out-of-sample (other classes) |
| --- | --- | --- |
""" + "\n".join(summary_rows() + retrieval_rows() + issue22_summary) + "\n"

validation = corr["steiner_vs_exact"]
def first_table(path):
    """The first markdown table of a generated file (empty when the file is absent)."""
    if not os.path.exists(path):
        return ""
    lines, started = [], False
    for line in open(path):
        if line.startswith("|"):
            started = True
            lines.append(line.rstrip("\n"))
        elif started:
            break
    return "\n".join(lines)


def further_evaluations():
    """The handedness and flip evaluations, each made by its own command (docs/chirality.md,
    docs/flips.md) into its own files; their headline tables are repeated here."""
    parts = []
    chirality = first_table("docs/results/chirality.md")
    if chirality:
        parts.append(f"""## Handedness on real hands (`srd eval chirality`, docs/chirality.md)

The 20 SHREC'07 hands and their exact mirrors, and the chiral humanoid in 10 poses and their
mirrors; `--chirality any`'s decision against the true handedness relation. In-sample: hands
181-190 among themselves and the humanoids (every new choice was made there); out-of-sample:
queries 191-200 against all 39 others. Below an SRD margin of 0.2 the protrusion frame decides,
read on the best assignment that keeps or reverses the extremes' cyclic order around the palm
(docs/design.md §4.4, §4.6). *Tips*: the SRD of the five labelled tips alone (the permutation test's
upper bound); *palm*: the source's palm frame carried through the sparse map. AUC same and own
mirror: the `same` order of Retrieve (decided same-handed by similarity, then the rest by
ascending margin).

{chirality}

![Accuracy and coverage of the decisions kept at a margin threshold](results/chirality_margin.png)
""")
    flips = first_table("docs/flips/flips.md")
    if flips:
        parts.append(f"""## Flips on shapes never used for tuning (`srd eval flips`, docs/flips.md)

New humanoid poses (sitting, crouching, crossed limbs; closed and with hands and feet cut off) and
the 18 BIM human pairs on SHREC'07 humans remeshed to 0.5× and 2× (CGAL isotropic remeshing, the
labelled vertices kept). Nothing was tuned on these shapes.

{flips}
""")
    retrieval = table_starting("docs/retrieval.md", "| method | queries |")
    if retrieval:
        parts.append(f"""## Retrieval (`srd eval retrieval`, docs/retrieval.md)

All 220 SHREC'07 meshes of the 11 classes, each querying the other 219 (PSB definitions);
columns 1-10 are the in-sample queries (where the parameters were chosen), 11-20 out-of-sample.

{retrieval}

![Precision-recall](images/retrieval_pr.png)
""")
    auto = first_table("docs/results/klf11_auto_table.md")
    if auto:
        parts.append(f"""## KLF11 with label-free consensus (`+auto`, docs/results/klf11_auto.md)

The consensus collection of each pair is the source's top 8 by Retrieve's ranking over all 220
meshes (no class label reaches the matcher), beside the class-label consensus and BIM.

{auto}
""")
    parts.append(flip_calibration_and_loco())
    return "\n".join(p for p in parts if p) + "\n" if any(parts) else ""


def flip_calibration_and_loco():
    """The flip detector's calibration on every KLF11 pair of the 11 classes and the
    leave-one-class-out study (docs/flips_calibration.py and docs/loco_report.py, run by
    docs/make_flips.sh into docs/results/flips_calibration.* and docs/results/loco.*; docs/flips.md
    has the analysis). Empty when they were not run."""
    parts = []
    path = os.path.join(out, "flips_calibration.md")
    if os.path.exists(path):
        parts.append(f"""## The flip detector on every KLF11 pair (`orientation_consistency`, docs/flips.md)

{open(path).read().split(chr(10), 2)[2].strip()}

![Precision and recall against the threshold](results/flips_calibration.png)
""")
    repair = table_starting("docs/flips/tables.md", "| class | sample | method | pairs | flagged |")
    by_sample = table_starting("docs/flips/tables.md", "| method | threshold | pair sample |")
    if repair:
        parts.append(f"""## The flip repair on every KLF11 pair (`+repair`, docs/flips.md)

On a flagged match (consistency below the threshold) the repair tries the sign search's other extreme
assignments and the partial search's, and keeps the most consistent if it reaches the threshold.
Fixed: flipped before, not after; broke: not flipped before, flipped after. *sample*: the class's
status for the matcher's tuned parameters (human, hand, armadillo in-sample).

{repair}

By pair sample (in: both meshes among 1-10 of their class; out: both among 11-20; mixed: one of each),
pooled over the 11 classes:

{by_sample}
""")
    path = os.path.join(out, "loco.md")
    if os.path.exists(path):
        parts.append(f"""## Leave-one-class-out (`srd eval loco`, docs/loco_report.py)

{open(path).read().split(chr(10), 2)[2].strip()}
""")
    return "\n".join(parts) + "\n" if parts else ""


print(f"""# Results: the paper's §6 on SHREC'07

Generated by `bash docs/make_results.sh` (this file and `docs/results/` are its output; do not edit
by hand — the analysis comes from `docs/results_notes.md`). Data: `{corr['data']}`
read in place. Wall time of this run: permutation test {read('permutation.time')}, correspondence
{read('correspondence.time')} (2 cores, shared).

{summary}
## Targets of issue 4

| target | measured | goal | |
| --- | --- | --- | --- |
""" + "\n".join(rows) + (f"""

## Targets of issue 22 (flips: the detector, the repair, unseen shapes; docs/flips.md)

{sum(r.endswith("| met |") for r in issue22_rows)} of {len(issue22_rows)} rows met. The Match RPC latency
target (p50 ≤ 2 ms) is measured by tests/server_bench.cpp (docs/speed.md), not here.

| target | measured | goal | |
| --- | --- | --- | --- |
""" + "\n".join(issue22_rows) if issue22_rows else "") + f"""

## Permutation test (the paper's Figure 5)

Every unordered pair of a class (humans: BIM's 18 models), all 120 permutations of the target's
five labelled points; the identity's rank counts ties against it. SRD = `{primary}` (k bins,
metric), chirality same; `srd_mirror` compares with the target's mirrored SRDs (for hands).
Hands are split by the handedness test of `client/eval/evaluation.hpp` (`hand_handedness`).

{read('permutation.md')}

{permutation_figures}

### Binning study: the same test with soft bins (`SrdOptions::soft_bins`, `--binning soft`)

Each face's area split bilinearly between the bins whose centres bracket its (θ1, θ2), circularly
across ±π; hard binning (above, the default) puts θ = π − ε and −π + ε in opposite corners.

{read('permutation_soft.md').split('Parameter study')[-1].split(chr(10), 1)[-1].strip() if os.path.exists(os.path.join(out, 'permutation_soft.md')) else '(not run)'}

### Weighting study: the same test with area weights only (`--gradient-weight 0`, the paper's)

Faces weighted by area alone instead of area × Π min(|∇f| / median, 1)^0.25 over the four
gradients (`SrdOptions::gradient_weight`, the default above).

{read('permutation_area.md').split('Parameter study')[-1].split(chr(10), 1)[-1].strip() if os.path.exists(os.path.join(out, 'permutation_area.md')) else '(not run)'}

## KLF11 correspondence on the BIM pairs (the paper's Figure 7)

Every labelled vertex of the source mapped through `Matcher` (dense map), error = geodesic
distance on the target (area 1) to the same label; flipped = mean error against the symmetric
labels (`cK.sym.info`) below the mean error against the true ones. Time per pair = both shapes'
feature computations + the match (as for two new shapes); BIM's is its files' `Time`.

{read('correspondence.md')}

{klf11_figures}

Evaluation geodesics: Dijkstra on a Steiner graph with {corr['steiner_points_per_edge']} points per edge
(`client/eval/exact_geodesic.hpp`), checked against CGAL's exact polyhedral geodesics in the same run
on {len(validation)} target meshes (table above); on the unit-area sphere against the great circle in
`tests/exact_geodesic_test.cpp`.

""" + further_evaluations() + (open("docs/results_notes.md").read() if os.path.exists("docs/results_notes.md") else ""))
