#!/bin/sh
# The scaling checks of results/performance.md, with `refshade bench --scene`.
#
#   sh benches/scaling.sh [REFSHADE] [ROUNDS] > results/perf/scaling.md
#
# Every configuration is timed ROUNDS times (default 3), the rounds interleaved so a slow
# moment of a shared machine falls on all configurations alike; each figure is the median of
# 3 renders after a warm-up (render alone) and of 3 whole-process runs.
#   triangles: tess_sphere tessellation 50 / 158 / 500 = 9,800 / 99,224 / 998,000, 512^2, 16 spp
#   pixels:    the 99,224-triangle sphere at 256^2 / 512^2 / 1024^2, 16 spp
#   samples:   the 99,224-triangle sphere at 512^2, 4 / 16 / 64 spp
#   memory:    998,000 triangles at 1024^2, 16 spp
set -e
R=${1:-target/release/refshade}
ROUNDS=${2:-3}
T=$(mktemp -d)
for n in 50 158 500; do
    sed "s/tessellation = 158/tessellation = $n/" benches/scenes/sphere100k.toml > "$T/sphere_n$n.toml"
done
row() { "$R" bench --runs 3 "$@" 2>/dev/null | grep '^| sphere'; }
echo "| config | scene | resolution | spp | triangles | load + build s | render s, median (range) | M samples/s | process s, median (range) | peak MB | error vs reference |"
echo "|---|---|---|---|---|---|---|---|---|---|---|"
for round in $(seq "$ROUNDS"); do
    for n in 50 158 500; do
        echo "| triangles (round $round) $(row --scene "$T/sphere_n$n.toml" --spp 16)"
    done
    for s in 256 512 1024; do
        echo "| pixels (round $round) $(row --scene "$T/sphere_n158.toml" --spp 16 --width $s --height $s)"
    done
    for spp in 4 16 64; do
        echo "| samples (round $round) $(row --scene "$T/sphere_n158.toml" --spp $spp)"
    done
done
echo "| memory $(row --scene "$T/sphere_n500.toml" --spp 16 --width 1024 --height 1024)"
rm -r "$T"
