#!/bin/sh
# Instruction counts of the render work for the scaling targets of results/performance.md.
# Wall time on this shared machine scatters by 10-30 %, which hides a 3 % effect; valgrind's
# callgrind counts the instructions executed, which are the same in every run. Counted:
# render_tile (camera rays, traversal, shading, sums) on one thread; scene loading, the BVH
# build and file output are excluded. Valgrind reports no AVX-512, so the AVX2 kernel runs.
#   sh benches/instructions.sh [REFSHADE] > results/perf/instructions.md
# Needs valgrind (apt-get install valgrind).
set -e
R=${1:-target/release/refshade}
D=$(mktemp -d)
sh benches/unused_features.sh "$D" >/dev/null
count() { # scene, extra args...
	s=$1
	shift
	valgrind --tool=callgrind --callgrind-out-file="$D/cg.out" \
		--toggle-collect='refshade::render::render_tile' \
		"$R" render "$s" -o "$D/x.png" --quiet --threads 1 "$@" 2>&1 |
		sed -n 's/.*Collected : \([0-9]*\).*/\1/p'
}
ratio() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.4f", a / b }'; }
echo "| case | instructions | ratio to its base | expected |"
echo "|---|---|---|---|"
b=$(count "$D/base.toml" --width 128 --height 128 --spp 4)
echo "| headline sphere, 128x128, 4 spp (base) | $b | 1 | - |"
p=$(count "$D/base.toml" --width 256 --height 256 --spp 4)
echo "| 256x256 (4x pixels) | $p | $(ratio "$p" "$b") | 4 |"
q=$(count "$D/base.toml" --width 512 --height 512 --spp 4)
echo "| 512x512 (4x the pixels of 256x256) | $q | $(ratio "$q" "$p") | 4 |"
s=$(count "$D/base.toml" --width 128 --height 128 --spp 16)
echo "| 16 spp (4x samples) | $s | $(ratio "$s" "$b") | 4 |"
for v in unused_material cull max_depth1; do
	c=$(count "$D/$v.toml" --width 128 --height 128 --spp 4)
	echo "| $v (unused feature) | $c | $(ratio "$c" "$b") | 1 |"
done
rm -rf "$D"
