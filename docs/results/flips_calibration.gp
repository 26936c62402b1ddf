set terminal svg size 900,400 dynamic font 'sans,11'
set output 'docs/results/flips_calibration.svg'
set title 'flip detector: precision and recall against the threshold (11 BIM classes)' noenhanced
set xlabel 'threshold on orientation_consistency (flagged below)' noenhanced
set ylabel 'precision / recall'
set xrange [0:1]
set yrange [0:1.02]
set grid
set key outside right top vertical Left reverse noenhanced
set arrow from 0.79,0 to 0.79,1.02 nohead lc rgb '#000000' dt 2
plot 'docs/results/flips_calibration.dat' index 0 using 1:2 with lines lc rgb '#1f77b4' lw 2 dt 1 title 'paper: precision, pairs 1-10 (in-sample)', \
     'docs/results/flips_calibration.dat' index 0 using 1:3 with linespoints pt 7 ps 0.3 lc rgb '#1f77b4' lw 1 dt 1 title 'paper: recall, pairs 1-10 (in-sample)', \
     'docs/results/flips_calibration.dat' index 1 using 1:2 with lines lc rgb '#1f77b4' lw 2 dt 2 title 'paper: precision, pairs 11-20 (out-of-sample)', \
     'docs/results/flips_calibration.dat' index 1 using 1:3 with linespoints pt 7 ps 0.3 lc rgb '#1f77b4' lw 1 dt 2 title 'paper: recall, pairs 11-20 (out-of-sample)', \
     'docs/results/flips_calibration.dat' index 2 using 1:2 with lines lc rgb '#9467bd' lw 2 dt 1 title 'repair candidates: precision, pairs 1-10 (in-sample)', \
     'docs/results/flips_calibration.dat' index 2 using 1:3 with linespoints pt 7 ps 0.3 lc rgb '#9467bd' lw 1 dt 1 title 'repair candidates: recall, pairs 1-10 (in-sample)', \
     'docs/results/flips_calibration.dat' index 3 using 1:2 with lines lc rgb '#9467bd' lw 2 dt 2 title 'repair candidates: precision, pairs 11-20 (out-of-sample)', \
     'docs/results/flips_calibration.dat' index 3 using 1:3 with linespoints pt 7 ps 0.3 lc rgb '#9467bd' lw 1 dt 2 title 'repair candidates: recall, pairs 11-20 (out-of-sample)', \
     1/0 with lines lc rgb '#000000' dt 2 title 'paper: threshold chosen on pairs 1-10 (0.79)'
