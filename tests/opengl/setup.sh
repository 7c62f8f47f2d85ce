#!/usr/bin/env bash
# Installs what tests/opengl/render.py needs: Mesa's llvmpipe through EGL (Debian packages) and
# the pinned Python packages in requirements.txt. Idempotent: when everything is present it
# only checks (no apt-get update, no pip download) and finishes in about a second.
#   bash tests/opengl/setup.sh          # install if missing, then print the GL renderer
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
PY="${PYTHON:-python3}"

debs=(libegl1 libegl-mesa0 libgl1-mesa-dri)
missing=()
for p in "${debs[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if ((${#missing[@]})); then
  echo "setup.sh: installing Debian packages: ${missing[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# pip only when a pinned requirement is not satisfied as pinned.
if ! "$PY" - "$here/requirements.txt" <<'PYEOF'
import sys
from importlib.metadata import version, PackageNotFoundError
ok = True
for line in open(sys.argv[1]):
    line = line.split("#", 1)[0].strip()
    if not line:
        continue
    name, want = line.split("==")
    try:
        have = version(name)
    except PackageNotFoundError:
        have = None
    if have != want:
        print(f"setup.sh: {name} is {have}, want {want}")
        ok = False
sys.exit(0 if ok else 1)
PYEOF
then
  "$PY" -m pip install --quiet --disable-pip-version-check -r "$here/requirements.txt"
fi

# Smoke check: a headless EGL context on llvmpipe.
"$PY" - <<'PYEOF'
import moderngl
ctx = moderngl.create_standalone_context(backend="egl")
print("setup.sh: OK:", ctx.info["GL_RENDERER"], "|", ctx.info["GL_VERSION"])
ctx.release()
PYEOF
