"""docs/scale_plot.py: the cost of one srd-server node against its size (docs/scale.md).

Reads docs/scale/schema5_N.json (the last line of each: the quiet `scale_bench --shapes N --json` runs
of store schema 5, docs/scale.md) and writes
docs/images/scale_cost.svg and .png (gnuplot, librsvg2-bin), styled like docs/results_report.py."""
import glob
import json
import os
import re
import subprocess

here = os.path.dirname(os.path.abspath(__file__))
files = [f for f in glob.glob(os.path.join(here, "scale", "schema5_*.json"))
         if re.fullmatch(r"schema5_\d+\.json", os.path.basename(f))]
runs = sorted((json.loads(open(f).read().strip().splitlines()[-1]) for f in files), key=lambda r: r["shapes"])
dat = os.path.join(here, "scale", "scale_cost.dat")
with open(dat, "w") as f:
    f.write("# shapes rss_mb startup_s p50_ms p99_ms qps disk_kb_per_shape first_p99_ms\n")
    for r in runs:  # warm p50/p99; first_p99_ms: the calls right after the start (scale_bench)
        f.write(f"{r['shapes']} {r['rss_mb']} {r['startup_s']} {r['retrieve_p50_ms']} {r['retrieve_p99_ms']} "
                f"{r['qps_8_clients']} {r['disk_kb_per_shape']} {r.get('first_p99_ms', 'NaN')}\n")
images = os.path.join(here, "images")
svg = os.path.join(images, "scale_cost.svg")
gp = f"""set terminal svg size 760,400 dynamic font 'sans,11'
set output '{svg}'
set title 'srd-server: cost against stored shapes (scale_bench)' noenhanced
set xlabel 'stored shapes'
set ylabel 'ms, MB, s'
set logscale xy
set grid
set key outside right top vertical Left reverse noenhanced
plot '{dat}' using 1:5 with linespoints lc rgb '#d62728' lw 3 dt 1 title 'Retrieve k=10 p99, warm (ms)', \\
     '{dat}' using 1:8 with linespoints lc rgb '#d62728' lw 2 dt 3 title 'p99, first calls after start (ms)', \\
     '{dat}' using 1:4 with linespoints lc rgb '#ff7f0e' lw 2 dt 2 title 'Retrieve k=10 p50, warm (ms)', \\
     '{dat}' using 1:2 with linespoints lc rgb '#1f77b4' lw 2 dt 1 title 'RSS after start (MB)', \\
     '{dat}' using 1:3 with linespoints lc rgb '#2ca02c' lw 2 dt 1 title 'start-up (s)'
"""
subprocess.run(["gnuplot"], input=gp, text=True, check=True)
subprocess.run(["rsvg-convert", "-b", "white", "-o", svg[:-4] + ".png", svg], check=True)
print(f"{len(runs)} runs -> {svg}")
