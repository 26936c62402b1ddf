set terminal svg size 900,400 dynamic font 'sans,11'
set output 'docs/flips/detector.svg'
set title 'orientation_consistency of every KLF11 pair (paper, dense map): flipped pairs in red' noenhanced
set ylabel 'orientation_consistency'
set yrange [0:1]
set grid ytics
set xtics ('human' 8.5, 'hand' 30.5, 'armadillo' 53.5, 'glasses' 76.5, 'airplane' 99.5, 'ant' 122.5, 'teddy' 145.5, 'plier' 168.5, 'fish' 191.5, 'bird' 214.5, 'fourleg' 237.5) rotate by -30 noenhanced
set key outside right top vertical Left reverse noenhanced
plot 'docs/flips/detector.dat' using 1:($3 == 0 ? $2 : 1/0) with points pt 7 ps 0.6 lc rgb '#1f77b4' title 'not flipped', \
     'docs/flips/detector.dat' using 1:($3 == 1 ? $2 : 1/0) with points pt 9 ps 0.9 lc rgb '#d62728' title 'flipped (KLF11)', \
     0.5 with lines lc rgb '#000000' dt 2 title 'threshold 0.5'
