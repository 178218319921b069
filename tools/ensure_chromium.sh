#!/bin/sh
# Chromium for the browser test of the 3D view (tests/sitl/test_gcs_view.py): `make test` runs this first.
# Installed with apt-get when it is missing and this runs as root on Debian/Ubuntu (a fresh CI machine);
# otherwise it says what is missing and goes on: that test then fails saying so, it never passes without a browser.
set -eu
for name in chromium chromium-browser google-chrome; do
    if command -v "$name" >/dev/null 2>&1; then
        exit 0
    fi
done
if [ -n "${UAVM_CHROMIUM:-}" ] && [ -x "$UAVM_CHROMIUM" ]; then
    exit 0
fi
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "tools/ensure_chromium.sh: installing chromium (apt-get) for the browser test of the 3D view"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends chromium >/dev/null
    exit 0
fi
echo "tools/ensure_chromium.sh: no Chromium and not root with apt-get: install chromium (or set UAVM_CHROMIUM);" \
     "tests/sitl/test_gcs_view.py will fail until then" >&2
