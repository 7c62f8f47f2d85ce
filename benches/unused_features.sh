#!/bin/sh
# Scenes for the "an unused feature costs nothing" check of results/performance.md: the
# headline sphere (benches/scenes/sphere100k.toml) and three variants that switch something
# on that the picture does not use. Writes them to DIR (default /tmp/refshade-unused).
#   unused_material.toml  an extra translucent material no object uses (sets the scene's
#                         translucency flag)
#   cull.toml             back_faces = "cull" on a closed sphere seen from outside (nothing
#                         is culled)
#   max_depth1.toml       render.max_depth = 1 on an opaque scene (no ray continues anyway)
# Time each against the base, e.g. hyperfine -N -w 1 -r 10 \
#   'refshade render DIR/base.toml -o /tmp/a.png --quiet' \
#   'refshade render DIR/unused_material.toml -o /tmp/b.png --quiet'
set -e
D=${1:-/tmp/refshade-unused}
mkdir -p "$D"
S=benches/scenes/sphere100k.toml
cp "$S" "$D/base.toml"
{ cat "$S"; printf '\n[materials.unused]\ndiffuse = [0.5, 0.5, 0.5, 0.5]\n'; } > "$D/unused_material.toml"
sed 's/^shadows = false/shadows = false\nback_faces = "cull"/' "$S" > "$D/cull.toml"
sed 's/^shadows = false/shadows = false\nmax_depth = 1/' "$S" > "$D/max_depth1.toml"
echo "$D"
