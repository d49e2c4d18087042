#!/usr/bin/env bash
# Install Debian's chromium, which the browser test of the explorer drives through Playwright (Playwright's own
# browser download is not reachable here), when it is missing, and say so. Exit 0 when /usr/bin/chromium runs;
# exit 2 (and the test says it is skipped, and why) when it cannot be installed.
set -uo pipefail
BIN=/usr/bin/chromium

if [ -x "$BIN" ] && "$BIN" --version >/dev/null 2>&1; then
  echo "==> Browser present ($("$BIN" --version 2>/dev/null | head -1))"
  exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
  echo "ensure_chromium: no apt-get: install Chromium as $BIN for the browser test" >&2
  exit 2
fi
if [ "$(id -u)" -eq 0 ]; then SUDO=""; elif command -v sudo >/dev/null 2>&1; then SUDO="sudo"; else
  echo "ensure_chromium: not root and no sudo; run as root: apt-get install -y --no-install-recommends chromium" >&2
  exit 2
fi
echo "==> Installing Debian's chromium for the explorer's browser test (a minute on a fresh machine)"
export DEBIAN_FRONTEND=noninteractive
if ! { $SUDO apt-get update -qq && $SUDO apt-get install -y -qq --no-install-recommends chromium >/dev/null; }; then
  echo "ensure_chromium: apt-get could not install chromium" >&2
  exit 2
fi
echo "==> Installed $("$BIN" --version 2>/dev/null | head -1)"
