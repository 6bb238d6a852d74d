#!/usr/bin/env bash
# Sets up the Python side of `tofpipe crosscheck` on a fresh Debian machine:
# Debian's libllvm19 (Dr.Jit's LLVM backend; LLVM 15/16 abort, 14 is too old)
# and a venv with the pinned packages. Usage: setup.sh [VENV_DIR]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
venv="${1:-$here/../../target/crosscheck-venv}"
if ! ls /usr/lib/x86_64-linux-gnu/libLLVM*19* >/dev/null 2>&1 && [ -z "${DRJIT_LIBLLVM_PATH:-}" ]; then
    if [ "$(id -u)" = 0 ]; then
        echo "installing libllvm19 (Debian)"
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libllvm19 >/dev/null
    else
        echo "libLLVM 19 is missing: install Debian's libllvm19 or set DRJIT_LIBLLVM_PATH" >&2
        exit 1
    fi
fi
# mitransient refuses to import before a Mitsuba variant is chosen.
if ! "$venv/bin/python" -c 'import mitsuba as mi; mi.set_variant("llvm_ad_mono"); import mitransient' >/dev/null 2>&1 || ! cmp -s "$here/requirements.txt" "$venv/.requirements.txt"; then
    echo "creating $venv"
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q --disable-pip-version-check -r "$here/requirements.txt"
    cp "$here/requirements.txt" "$venv/.requirements.txt"
fi
