set terminal svg size 760,400 dynamic font 'sans,11'
set output 'docs/results/klf11_teddy.svg'
set title 'KLF11, teddy (out-of-sample): every method' noenhanced
set xlabel 'geodesic error (area-1 units)'
set ylabel 'fraction of labelled points'
set xrange [0:0.25]
set yrange [0:1]
set grid
set key outside right top vertical Left reverse noenhanced
plot 'docs/results/klf11_teddy_paper.dat' using 1:2 with lines lc rgb '#1f77b4' lw 2 dt 1 title 'SRD paper', \
     'docs/results/klf11_teddy_exhaustive.dat' using 1:2 with lines lc rgb '#2ca02c' lw 2 dt 1 title 'SRD exhaustive', \
     'docs/results/klf11_teddy_partial.dat' using 1:2 with lines lc rgb '#ff7f0e' lw 2 dt 1 title 'SRD partial', \
     'docs/results/klf11_teddy_partial+consensus.dat' using 1:2 with lines lc rgb '#d62728' lw 2 dt 1 title 'SRD partial+consensus', \
     'docs/results/klf11_teddy_paper+zoomout.dat' using 1:2 with lines lc rgb '#1f77b4' lw 2 dt 2 title 'SRD paper+zoomout', \
     'docs/results/klf11_teddy_exhaustive+zoomout.dat' using 1:2 with lines lc rgb '#2ca02c' lw 2 dt 2 title 'SRD exhaustive+zoomout', \
     'docs/results/klf11_teddy_partial+zoomout.dat' using 1:2 with lines lc rgb '#ff7f0e' lw 2 dt 2 title 'SRD partial+zoomout', \
     'docs/results/klf11_teddy_partial+consensus+zoomout.dat' using 1:2 with lines lc rgb '#d62728' lw 2 dt 2 title 'SRD partial+consensus+zoomout', \
     'docs/results/klf11_teddy_paper:any.dat' using 1:2 with lines lc rgb '#1f77b4' lw 2 dt 3 title 'SRD paper:any', \
     'docs/results/klf11_teddy_exhaustive:any.dat' using 1:2 with lines lc rgb '#2ca02c' lw 2 dt 3 title 'SRD exhaustive:any', \
     'docs/results/klf11_teddy_bim.dat' using 1:2 with lines lc rgb '#000000' lw 3 dt 1 title 'BIM (its files)'
