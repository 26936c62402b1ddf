set terminal svg size 560,400 dynamic
set output 'docs/results/klf11_armadillo.svg'
set title 'KLF11 on the BIM pairs: armadillo'
set xlabel 'geodesic error (area-1 units)'
set ylabel 'fraction of labelled points'
set xrange [0:0.25]
set yrange [0:1]
set key bottom right
set grid
plot 'docs/results/klf11_armadillo_paper.dat' using 1:2 with lines lw 2 title 'SRD paper', \
     'docs/results/klf11_armadillo_exhaustive.dat' using 1:2 with lines lw 2 title 'SRD exhaustive', \
     'docs/results/klf11_armadillo_partial.dat' using 1:2 with lines lw 2 title 'SRD partial', \
     'docs/results/klf11_armadillo_partial+consensus.dat' using 1:2 with lines lw 2 title 'SRD partial+consensus', \
     'docs/results/klf11_armadillo_paper+zoomout.dat' using 1:2 with lines lw 2 title 'SRD paper+zoomout', \
     'docs/results/klf11_armadillo_exhaustive+zoomout.dat' using 1:2 with lines lw 2 title 'SRD exhaustive+zoomout', \
     'docs/results/klf11_armadillo_partial+zoomout.dat' using 1:2 with lines lw 2 title 'SRD partial+zoomout', \
     'docs/results/klf11_armadillo_partial+consensus+zoomout.dat' using 1:2 with lines lw 2 title 'SRD partial+consensus+zoomout', \
     'docs/results/klf11_armadillo_paper:any.dat' using 1:2 with lines lw 2 title 'SRD paper:any', \
     'docs/results/klf11_armadillo_exhaustive:any.dat' using 1:2 with lines lw 2 title 'SRD exhaustive:any', \
     'docs/results/klf11_armadillo_bim.dat' using 1:2 with lines lw 2 title 'BIM (its files)'
