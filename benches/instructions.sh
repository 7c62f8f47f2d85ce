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
		--toggle-collect='refshade::render::tiles::render_tile' \
		"$R" render "$s" -o "$D/x.png" --quiet --threads 1 "$@" 2>&1 |
		sed -n 's/.*Collected : \([0-9]*\).*/\1/p'
}
ratio() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.4f", a / b }'; }
echo "| case | instructions | ratio to its base | expected |"
echo "|---|---|---|---|"
# At 16 spp and more a 16-lane packet is one pixel's samples (render.rs): the packet shape is
# fixed, so this ladder measures the cost of more pixels and more samples alone.
b=$(count "$D/base.toml" --width 256 --height 256 --spp 16)
echo "| headline sphere, 256x256, 16 spp (base) | $b | 1 | - |"
p=$(count "$D/base.toml" --width 512 --height 512 --spp 16)
echo "| 512x512 (4x pixels) | $p | $(ratio "$p" "$b") | 4 |"
s=$(count "$D/base.toml" --width 256 --height 256 --spp 64)
echo "| 64 spp (4x samples) | $s | $(ratio "$s" "$b") | 4 |"
for v in unused_material cull max_depth1; do
	c=$(count "$D/$v.toml" --width 256 --height 256 --spp 16)
	echo "| $v (unused feature) | $c | $(ratio "$c" "$b") | 1 |"
done
# Below 16 spp a packet spans 16 / spp pixels, so coarser pixels and fewer samples make it
# less coherent: these ratios fall under 4 because the cost per sample falls.
l=$(count "$D/base.toml" --width 128 --height 128 --spp 4)
echo "| 128x128, 4 spp (base of the two rows below) | $l | 1 | - |"
q=$(count "$D/base.toml" --width 256 --height 256 --spp 4)
echo "| 256x256, 4 spp (4x pixels) | $q | $(ratio "$q" "$l") | 4 or less |"
echo "| 256x256, 16 spp (4x samples of the row above) | $b | $(ratio "$b" "$q") | 4 or less |"
rm -rf "$D"
