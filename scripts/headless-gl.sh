#!/bin/sh
# Makes a headless OpenGL backend available for the rendering tests and videos:
# Debian's EGL (MUJOCO_GL=egl) and OSMesa (MUJOCO_GL=osmesa) packages, installed with apt-get
# where they are missing and we may (root). Never fails: without them the rendering tests
# skip with a message that names these packages.
PKGS="libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6"
missing=""
for p in $PKGS; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -z "$missing" ]; then
  exit 0
fi
if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
  echo "headless-gl: installing$missing" >&2
  (apt-get install -y --no-install-recommends $missing >/dev/null 2>&1 \
    || { apt-get update >/dev/null 2>&1 && apt-get install -y --no-install-recommends $missing >/dev/null 2>&1; }) \
    || echo "headless-gl: could not install$missing; the rendering tests will skip" >&2
else
  echo "headless-gl: missing$missing (install them as root: apt-get install$missing); the rendering tests will skip" >&2
fi
exit 0
