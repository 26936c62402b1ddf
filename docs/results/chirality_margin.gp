set terminal svg size 760,400 dynamic font 'sans,11'
set output 'docs/results/chirality_margin.svg'
set title 'Handedness decisions kept at chirality_margin >= threshold' noenhanced
set xlabel 'chirality\_margin threshold'
set ylabel 'fraction'
set xrange [0:1]
set yrange [0:1.02]
set grid
set key outside right top vertical Left reverse noenhanced
plot 'docs/results/chirality_margin_hands_in_sample.dat' using 1:3 with lines lc rgb '#1f77b4' lw 2 dt 1 title 'hands in-sample: accuracy', \
     'docs/results/chirality_margin_hands_in_sample.dat' using 1:2 with lines lc rgb '#1f77b4' lw 2 dt 2 title 'hands in-sample: coverage', \
     'docs/results/chirality_margin_hands_out_of_sample.dat' using 1:3 with lines lc rgb '#d62728' lw 2 dt 1 title 'hands out-of-sample: accuracy', \
     'docs/results/chirality_margin_hands_out_of_sample.dat' using 1:2 with lines lc rgb '#d62728' lw 2 dt 2 title 'hands out-of-sample: coverage', \
     'docs/results/chirality_margin_humanoids.dat' using 1:3 with lines lc rgb '#2ca02c' lw 2 dt 1 title 'humanoids: accuracy', \
     'docs/results/chirality_margin_humanoids.dat' using 1:2 with lines lc rgb '#2ca02c' lw 2 dt 2 title 'humanoids: coverage'
