#!/usr/bin/env bash
# rtbench set-up: installs what is missing, does nothing when everything is there (idempotent).
#
#   system packages (apt, as root or through sudo): povray, libllvm19, chromium, chromium-driver
#   .venv/ in the repository root with rtbench installed editable, with its test extras (its dependencies,
#   trimesh for mesh files among them: pyproject.toml; a venv missing one of IMPORTS is reinstalled), by uv
#   when it can be installed, else by pip (RTBENCH_NO_UV=1 forces pip)
#
# Anything that cannot be installed is named in one line with the command that would install it; the
# script then goes on (the engine is reported as missing by `rtbench doctor` and skipped by the suite).
set -u
cd "$(dirname "$0")/.."
ROOT=$(pwd)
VENV="$ROOT/.venv"
STAMP="$VENV/.rtbench-install-stamp"
APT_PACKAGES=(povray libllvm19 chromium chromium-driver)
did=0
problems=()

say() { printf 'rtbench setup: %s\n' "$*"; }

# --- system packages ---------------------------------------------------------------------------------
missing=()
for pkg in "${APT_PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
done
if [ ${#missing[@]} -gt 0 ]; then
    if [ "$(id -u)" -eq 0 ]; then SUDO=(); elif command -v sudo >/dev/null && sudo -n true 2>/dev/null; then SUDO=(sudo -n); else SUDO=(none); fi
    if [ "${SUDO[0]:-}" = none ] || ! command -v apt-get >/dev/null; then
        problems+=("could not install ${missing[*]} (no root, sudo or apt-get); fix: sudo apt-get install -y ${missing[*]}")
    else
        say "installing ${missing[*]} with apt-get"
        export DEBIAN_FRONTEND=noninteractive
        "${SUDO[@]}" apt-get update -qq >/dev/null 2>&1 || true
        for pkg in "${missing[@]}"; do
            if ! "${SUDO[@]}" apt-get install -y -qq "$pkg" >/dev/null 2>&1; then
                problems+=("could not install $pkg with apt-get; fix: sudo apt-get install -y $pkg")
            fi
        done
        did=1
    fi
fi

# --- the virtual environment -------------------------------------------------------------------------
PY=${PYTHON:-python3}
if [ ! -x "$VENV/bin/python" ]; then
    if ! "$PY" -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null; then
        say "ERROR: rtbench needs Python >= 3.11 ($PY is $("$PY" --version 2>&1)); fix: install python3.11 and rerun with PYTHON=python3.11"
        exit 1
    fi
    say "creating $VENV"
    "$PY" -m venv "$VENV" || { say "ERROR: could not create the venv; fix: sudo apt-get install -y python3-venv"; exit 1; }
    did=1
fi
want=$(cat pyproject.toml | sha256sum | cut -d' ' -f1)
have=$(cat "$STAMP" 2>/dev/null || true)
IMPORTS="harness, reference_tracer, trimesh"
if [ "$want" != "$have" ] || ! "$VENV/bin/python" -c "import $IMPORTS" 2>/dev/null; then
    # uv (installed into the venv by pip) resolves and installs the same packages ~10× faster than pip
    # (measured here: 25 s against 415 s for a new venv, same versions). uv does not read pip's configuration
    # (pip.conf's index or find-links), so when it is not there or fails, pip installs everything instead.
    installed=0
    if [ "${RTBENCH_NO_UV:-}" != 1 ] && { "$VENV/bin/python" -m uv --version >/dev/null 2>&1 \
            || "$VENV/bin/python" -m pip install -q --disable-pip-version-check uv >/dev/null 2>&1; }; then
        say "installing Python packages into .venv (uv pip install -e .[test])"
        if "$VENV/bin/python" -m uv pip install -q --python "$VENV/bin/python" -e ".[test]"; then
            installed=1
        else
            say "uv could not install the packages; trying pip"
        fi
    fi
    if [ $installed -eq 0 ]; then
        say "installing Python packages into .venv (pip install -e .[test])"
        if "$VENV/bin/python" -m pip install -q --disable-pip-version-check -e ".[test]" 2>&1 \
            | grep -v -e "^WARNING: Location" -e "^$" >&2; [ "${PIPESTATUS[0]}" -eq 0 ]; then
            installed=1
        fi
    fi
    if [ $installed -eq 1 ]; then
        echo "$want" > "$STAMP"
    else
        problems+=("pip could not install the Python packages; fix: $VENV/bin/python -m pip install -e '.[test]'")
    fi
    did=1
fi

for p in "${problems[@]}"; do say "$p"; done
if [ $did -eq 0 ] && [ ${#problems[@]} -eq 0 ]; then say "everything is installed; nothing to do"; fi
exit 0
