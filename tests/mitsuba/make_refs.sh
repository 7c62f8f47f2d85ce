#!/usr/bin/env bash
# Regenerate the Mitsuba reference renders of tests/mitsuba/refs/ and their manifest, or check
# that the committed ones are what Mitsuba renders (see make_refs.py for what is compared).
#
#   bash tests/mitsuba/make_refs.sh            # render all references, write refs/manifest.json
#   bash tests/mitsuba/make_refs.sh --check    # re-render into a temp dir; exit 1 on a mismatch
#
# Installs what it needs (setup.sh: LLVM 19 and the pinned Python packages) and builds refshade
# (cargo build --release) before exporting the scenes.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
eval "$(bash "$here/setup.sh" --env)"
(cd "$root" && cargo build --release --quiet)
exec "${PYTHON:-python3}" "$here/make_refs.py" "$@"
