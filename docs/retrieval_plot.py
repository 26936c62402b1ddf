"""The precision-recall plot of docs/retrieval.md from `srd eval retrieval --out JSON`.

python3 docs/retrieval_plot.py EVAL.json docs/images   ->  retrieval_pr.svg and .png (gnuplot,
rsvg-convert), the project's plot style (docs/results_report.py): fixed colours, distinct dash
types, the baselines dashed, the legend outside the data."""
import json, os, subprocess, sys, tempfile

data = json.load(open(sys.argv[1]))
out = sys.argv[2]
# Every curve its own colour and dash type, so coinciding curves stay apart (the match score
# alone is the previous Retrieve at k = 219: dotted over its solid grey); Retrieve (the k-reciprocal
# re-rank since 2026-12-18) red and thickest; the ShapeDNA baselines black and blue, dashed, as in every retrieval plot.
STYLE = {  # method -> (style, label)
    "srd_retrieve": ("lc rgb '#d62728' lw 3 dt 1", "srd Retrieve (k-reciprocal re-rank)"),
    "vector_expanded": ("lc rgb '#17becf' lw 2 dt 1", "73-float vector, expansion 3"),
    "vector47_expanded": ("lc rgb '#8c564b' lw 2 dt 1", "previous 47-float vector, expansion 3"),
    "vector_only": ("lc rgb '#ff7f0e' lw 2 dt 4", "retrieval vector alone"),
    "fused_w1": ("lc rgb '#9467bd' lw 2 dt 5", "expanded vector + match (w = 1)"),
    "previous": ("lc rgb '#7f7f7f' lw 2 dt 1", "previous Retrieve"),
    "rerank_only": ("lc rgb '#2ca02c' lw 2 dt 3", "match score alone (= previous at k = 219)"),
    "shapedna_log": ("lc rgb '#000000' lw 2 dt 2", "ShapeDNA, log λ (baseline)"),
    "shapedna_over_index": ("lc rgb '#1f77b4' lw 2 dt 2", "ShapeDNA, λ / i (baseline)"),
}
tmp = tempfile.mkdtemp()
series = []
for method, (style, label) in STYLE.items():
    if method not in data["methods"]:  # a run before the collection re-rank
        continue
    s = data["methods"][method]["overall"]
    dat = os.path.join(tmp, method + ".dat")
    with open(dat, "w") as f:
        for r, p in zip(s["recall"], s["precision"]):
            f.write(f"{r} {p}\n")
    series.append(f"'{dat}' using 1:2 with linespoints pt 7 ps 0.4 {style} title '{label}'")
svg = os.path.join(out, "retrieval_pr.svg")
gp = os.path.join(tmp, "pr.gp")
with open(gp, "w") as f:
    f.write("set terminal svg size 760,400 dynamic font 'sans,11'\n")
    f.write(f"set output '{svg}'\n")
    f.write(f"set title 'SHREC07 precision-recall: {data['meshes']} meshes, each querying the rest' noenhanced\n")
    f.write("set xlabel 'recall'\nset ylabel 'precision (interpolated)'\nset xrange [0:1]\nset yrange [0:1]\nset grid\n")
    f.write("set key outside right top vertical Left reverse noenhanced\n")
    f.write("plot " + ", \\\n     ".join(series) + "\n")
subprocess.run(["gnuplot", gp], check=True)
subprocess.run(["rsvg-convert", "-b", "white", "-o", svg[:-4] + ".png", svg], check=True)
