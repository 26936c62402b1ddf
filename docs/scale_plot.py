"""docs/scale_plot.py: the cost of one srd-server node against its size (docs/scale.md).

Plots the newest quiet `scale_bench --shapes N --json` runs with srd-server's defaults at each size
(the median of each size's runs; docs/scale.md says where each comes from):
  10k, 100k  docs/scale/heap_reserve_auto.json, the `--heap-reserve-mb 0` runs (the default), and
             its `auto` runs for the line of the first calls with `--heap-reserve-mb auto`;
  20k        docs/scale/ann_threshold.json, the graph's runs (the default from 20,000 shapes);
  1M         docs/scale/collection_rerank.json, the k-reciprocal re-rank's (the default order) second
             run (the first found the store's pages evicted from the page cache and is left out, as
             in docs/scale.md).
Writes docs/images/scale_cost.svg and .png (gnuplot, librsvg2-bin), styled like docs/results_report.py."""
import json
import os
import statistics
import subprocess

here = os.path.dirname(os.path.abspath(__file__))


def runs_of(name, keep):
    return [r for r in json.load(open(os.path.join(here, "scale", name)))["runs"] if keep(r)]


default = (runs_of("heap_reserve_auto.json", lambda r: r["flag"] == "--heap-reserve-mb 0")
           + runs_of("ann_threshold.json", lambda r: r["shapes"] == 20000 and r["ann_threshold"] < 20000)
           + runs_of("collection_rerank.json",
                     lambda r: r["shapes"] == 1000000 and r["order"].startswith("k-reciprocal") and r["run"] > 1))
reserved = runs_of("heap_reserve_auto.json", lambda r: r["flag"].startswith("auto: block cache + 64"))


def median(runs, shapes, key):
    values = [r[key] for r in runs if r["shapes"] == shapes and key in r]
    return statistics.median(values) if values else float("nan")


dat = os.path.join(here, "scale", "scale_cost.dat")
sizes = sorted({r["shapes"] for r in default})
with open(dat, "w") as f:
    f.write("# shapes rss_mb startup_s p50_ms p99_ms qps first_p99_ms first_p99_ms_heap_reserve_auto (medians)\n")
    for n in sizes:  # warm p50/p99 (after 1,000 calls); first_p99_ms: the first 400 calls after the start
        row = [median(default, n, k) for k in
               ("rss_mb", "startup_s", "retrieve_p50_ms", "retrieve_p99_ms", "qps_8_clients", "first_p99_ms")]
        f.write(f"{n} " + " ".join(f"{x:.3f}" for x in row) + f" {median(reserved, n, 'first_p99_ms'):.3f}\n")
images = os.path.join(here, "images")
svg = os.path.join(images, "scale_cost.svg")
gp = f"""set terminal svg size 760,400 dynamic font 'sans,11'
set output '{svg}'
set title 'srd-server: cost against stored shapes (scale_bench, defaults)' noenhanced
set xlabel 'stored shapes'
set ylabel 'ms, MB, s'
set logscale xy
set grid
set datafile missing 'nan'
set key outside right top vertical Left reverse noenhanced
plot '{dat}' using 1:5 with linespoints lc rgb '#d62728' lw 3 dt 1 title 'Retrieve k=10 p99, warm (ms)', \\
     '{dat}' using 1:7 with linespoints lc rgb '#d62728' lw 2 dt 3 title 'p99, first calls after start (ms)', \\
     '{dat}' using 1:8 with points lc rgb '#9467bd' pt 7 ps 1 title 'p99, first calls, --heap-reserve-mb auto (ms)', \\
     '{dat}' using 1:4 with linespoints lc rgb '#ff7f0e' lw 2 dt 2 title 'Retrieve k=10 p50, warm (ms)', \\
     '{dat}' using 1:2 with linespoints lc rgb '#1f77b4' lw 2 dt 1 title 'RSS after start (MB)', \\
     '{dat}' using 1:3 with linespoints lc rgb '#2ca02c' lw 2 dt 1 title 'start-up (s)'
"""
subprocess.run(["gnuplot"], input=gp, text=True, check=True)
subprocess.run(["rsvg-convert", "-b", "white", "-o", svg[:-4] + ".png", svg], check=True)
print(f"{len(sizes)} sizes, {len(default)} runs -> {svg}")
