#!/usr/bin/env bash
# Makes the Python virtual environment DIR (when missing) and installs the pinned REQUIREMENTS in it:
#   .ci/venv.sh DIR REQUIREMENTS
# Stock Debian's python3 has no `venv`/`ensurepip` (package python3-venv): when the first python3 on
# PATH cannot make one, Debian's python3 and python3-venv are installed and /usr/bin/python3 makes it.
set -euo pipefail
[ $# -eq 2 ] || { echo "usage: $0 DIR REQUIREMENTS" >&2; exit 2; }
venv="$1"
requirements="$2"

if [ ! -x "$venv/bin/pip" ]; then
  rm -rf "$venv"
  if ! { command -v python3 >/dev/null && python3 -m venv "$venv" 2>/dev/null; }; then
    rm -rf "$venv"
    echo "python3 cannot make a venv here: installing Debian's python3-venv" >&2
    apt-get update -qq >/dev/null
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3 python3-venv >/dev/null
    /usr/bin/python3 -m venv "$venv"
  fi
fi
"$venv/bin/pip" install --quiet --disable-pip-version-check -r "$requirements"
