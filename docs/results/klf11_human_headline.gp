set terminal svg size 760,400 dynamic font 'sans,11'
set output 'docs/results/klf11_human_headline.svg'
set title 'KLF11, human (in-sample): paper, best, BIM' noenhanced
set xlabel 'geodesic error (area-1 units)'
set ylabel 'fraction of labelled points'
set xrange [0:0.25]
set yrange [0:1]
set grid
set key outside right top vertical Left reverse noenhanced
plot 'docs/results/klf11_human_paper.dat' using 1:2 with lines lc rgb '#1f77b4' lw 2 dt 1 title 'SRD paper', \
     'docs/results/klf11_human_paper+zoomout.dat' using 1:2 with lines lc rgb '#1f77b4' lw 2 dt 2 title 'SRD paper+zoomout', \
     'docs/results/klf11_human_bim.dat' using 1:2 with lines lc rgb '#000000' lw 3 dt 1 title 'BIM (its files)'
