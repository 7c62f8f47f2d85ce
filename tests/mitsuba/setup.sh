#!/usr/bin/env bash
# Set up the Mitsuba 3 cross-check environment (idempotent; fast when already done).
#
#   bash tests/mitsuba/setup.sh            # installs, then prints the DRJIT_LIBLLVM_PATH line
#   eval "$(bash tests/mitsuba/setup.sh --env)"   # same, and exports it into this shell
#
# 1. Debian's libllvm19: Dr.Jit's LLVM backend fails with the machine's default LLVM 15
#    ("Cannot select: fmaximum"), so the llvm_ad_rgb variant must be pointed at LLVM 19.
# 2. The pinned Python packages of requirements.txt (mitsuba 3.9.1, drjit 1.5.0, numpy, pytest).
# Requires root (apt-get) the first time; later runs only check and print.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
py="${PYTHON:-python3}"
log() { echo "setup.sh: $*" >&2; }

if ! dpkg-query -W -f='${Status}' libllvm19 2>/dev/null | grep -q "install ok installed"; then
    log "installing libllvm19 from Debian"
    if ! apt-cache policy libllvm19 2>/dev/null | grep -q 'Candidate: [0-9]'; then
        apt-get update -qq
    fi
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libllvm19 >&2
fi

# Prefer the libLLVM-19.so name (a symlink); fall back to the versioned file it points at.
llvm="$(dpkg -L libllvm19 | grep -E '/libLLVM-19\.so$' | head -n 1 || true)"
[[ -n "$llvm" ]] || llvm="$(dpkg -L libllvm19 | grep -E '/libLLVM\.so\.19[0-9.]*$' | head -n 1 || true)"
if [[ -z "$llvm" || ! -e "$llvm" ]]; then
    echo "setup.sh: could not find libLLVM-19.so in 'dpkg -L libllvm19'" >&2
    exit 1
fi

# Compare installed versions with the pins; pip is only run when something differs.
if ! "$py" - "$here/requirements.txt" <<'PYEOF' 2>/dev/null
import sys
from importlib.metadata import version
for line in open(sys.argv[1]):
    line = line.split('#')[0].strip()
    if line:
        name, want = line.split('==')
        if version(name) != want:
            sys.exit(1)
PYEOF
then
    log "installing pinned Python packages"
    "$py" -m pip install -q --disable-pip-version-check -r "$here/requirements.txt" >&2
fi

if [[ "${1:-}" == "--env" ]]; then
    echo "export DRJIT_LIBLLVM_PATH=$llvm"
else
    echo "DRJIT_LIBLLVM_PATH=$llvm"
fi
