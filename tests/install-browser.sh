#!/bin/sh
# Headless Chromium for tests/test_report_browser.py: Debian's chromium package, installed
# with apt-get as root (or through sudo) when no Chromium is on the PATH. Does nothing else.
set -eu
for name in chromium chromium-browser google-chrome; do
    if command -v "$name" >/dev/null 2>&1; then
        exit 0
    fi
done
SUDO=""
if [ "$(id -u)" != "0" ]; then
    if command -v sudo >/dev/null 2>&1; then
        SUDO="sudo"
    else
        echo "tests/install-browser.sh: no Chromium, and not root: install Debian's chromium" \
             "package (apt-get install chromium), or the browser test fails" >&2
        exit 1
    fi
fi
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq chromium >/dev/null
