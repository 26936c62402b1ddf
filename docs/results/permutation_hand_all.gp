set terminal svg size 760,400 dynamic font 'sans,11'
set output 'docs/results/permutation_hand_all.svg'
set title 'Permutation test, hand (all)' noenhanced
set xlabel 'rank of the identity (among 120)'
set ylabel 'fraction of pairs with rank <= x'
set xrange [0.9:11]
set yrange [0:1]
set grid
set key outside right top vertical Left reverse noenhanced
set logscale x
set xtics (1, 2, 5, 10)
plot 'docs/results/permutation_hand_all_srd_k6_chi2.dat' using 1:2 with linespoints lc rgb '#d62728' lw 3 dt 1 pt 7 ps 0.6 title 'SRD (srd_k6_chi2)', \
     'docs/results/permutation_hand_all_srd_mirror.dat' using 1:2 with linespoints lc rgb '#ff7f0e' lw 2 dt 2 pt 7 ps 0.6 title 'SRD, mirrored target', \
     'docs/results/permutation_hand_all_icd.dat' using 1:2 with linespoints lc rgb '#1f77b4' lw 2 dt 1 pt 7 ps 0.6 title 'ICD', \
     'docs/results/permutation_hand_all_gdd.dat' using 1:2 with linespoints lc rgb '#2ca02c' lw 2 dt 1 pt 7 ps 0.6 title 'GDD'
