#!/usr/bin/env bash
# Install the Debian packages the PDF report needs, when they are missing, and say so.
#   xelatex and the LaTeX packages of nbconvert's template: texlive-xetex, texlive-fonts-recommended,
#   texlive-plain-generic; pandoc (nbconvert's Markdown to LaTeX); DejaVu fonts (Greek letters);
#   pdftotext from poppler-utils (the tests read the PDF back).
set -euo pipefail
PKGS=(texlive-xetex texlive-fonts-recommended texlive-plain-generic pandoc fonts-dejavu-core poppler-utils)

if ! command -v dpkg-query >/dev/null 2>&1; then
  # Not Debian: accept what is on PATH, or say what is needed.
  for cmd in xelatex pandoc pdftotext; do
    command -v "$cmd" >/dev/null 2>&1 || { echo "ensure_tex: '$cmd' not found; install a TeX distribution with XeLaTeX, pandoc and poppler" >&2; exit 2; }
  done
  echo "==> TeX toolchain found (xelatex, pandoc, pdftotext)"
  exit 0
fi

missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "==> Debian TeX packages present (${PKGS[*]})"
  exit 0
fi

echo "==> Installing the Debian packages the PDF needs: ${missing[*]} (a few minutes on a fresh machine)"
if [ "$(id -u)" -eq 0 ]; then SUDO=""; elif command -v sudo >/dev/null 2>&1; then SUDO="sudo"; else
  echo "ensure_tex: not root and no sudo; run as root: apt-get install -y --no-install-recommends ${missing[*]}" >&2
  exit 2
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "==> Installed ${missing[*]}"
