#!/usr/bin/env bash
# Regenerates the OpenGL reference images in tests/opengl/refs/ from tests/opengl/scenes/
# (refshade export, then render.py's renderer on Mesa llvmpipe), or with --check re-renders
# them into a temporary directory and fails if any pixel differs from the committed ones.
#   bash tests/opengl/make_refs.sh            # regenerate refs/ and refs/manifest.json
#   bash tests/opengl/make_refs.sh --check    # CI: exit 1 naming each drifted image
# Builds refshade (cargo build --release) and runs setup.sh first, so it works on a clean
# checkout.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
PY="${PYTHON:-python3}"
(cd "$root" && cargo build --release --quiet)
bash "$here/setup.sh" >&2
export REFSHADE="${REFSHADE:-$root/target/release/refshade}"
exec "$PY" "$here/make_refs.py" "$@"
