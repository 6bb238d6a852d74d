#!/usr/bin/env bash
# Creates the virtual environment of the example navigator (navigator.py):
# numpy and OpenEXR at the versions of requirements.txt beside this file.
# Usage: setup.sh [VENV_DIR] (default target/example-venv of the checkout).
# Does nothing when VENV_DIR already has them at those versions; quiet but
# for one line when it creates the environment, and errors.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
venv="${1:-$here/../../target/example-venv}"
python="${PYTHON:-python3}"
if ! command -v "$python" >/dev/null 2>&1; then
    echo "setup.sh: $python not found: the example navigator needs Python 3 with venv and pip" >&2
    exit 1
fi
if [ -x "$venv/bin/python" ] && cmp -s "$here/requirements.txt" "$venv/.requirements.txt" \
    && "$venv/bin/python" -c 'import numpy, OpenEXR' >/dev/null 2>&1; then
    exit 0
fi
if [ -e "$venv" ] && [ ! -f "$venv/pyvenv.cfg" ]; then
    echo "setup.sh: $venv exists and is not a virtual environment: not replaced (remove it or name another folder)" >&2
    exit 1
fi
echo "creating $venv"
if ! "$python" -m venv --clear "$venv"; then
    echo "setup.sh: '$python -m venv' failed: install Python's venv module (Debian: python3-venv)" >&2
    exit 1
fi
"$venv/bin/python" -m pip install -q --disable-pip-version-check -r "$here/requirements.txt"
cp "$here/requirements.txt" "$venv/.requirements.txt"
