#!/usr/bin/env bash
# Installs what the tests need on a fresh Debian machine with Rust: libclang (bindgen for the SUMO
# plugin) and a Python virtual environment in .venv with the pinned packages of
# tests/python/requirements.txt (SUMO 1.28 wheel, fmpy, libcosimpy, pytest, maturin, ray, pandas),
# then the leadpredict Python package (python/, built by maturin into the workspace's target dir,
# so it reuses the compiled core).
set -euo pipefail
cd "$(dirname "$0")/.."

need_apt=()
for pkg in libclang-dev python3-venv; do
  dpkg -s "$pkg" >/dev/null 2>&1 || need_apt+=("$pkg")
done
if [ ${#need_apt[@]} -gt 0 ]; then
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  echo "setup: installing ${need_apt[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need_apt[@]}" >/dev/null
fi

if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv"
  python3 -m venv .venv
fi
stamp=.venv/.requirements.sha
want=$(sha256sum tests/python/requirements.txt | cut -d' ' -f1)
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "setup: installing tests/python/requirements.txt into .venv"
  # --no-cache-dir: the wheels (SUMO, Ray) would be stored twice; a CI run died of a full disk.
  .venv/bin/pip install -q --disable-pip-version-check --no-cache-dir -r tests/python/requirements.txt
  echo "$want" > "$stamp"
fi

# The Python package: cargo rebuilds only what changed, pip replaces the installed wheel.
echo "setup: building and installing the leadpredict Python package (python/)"
PATH="$PWD/.venv/bin:$PATH" .venv/bin/pip install -q --disable-pip-version-check --no-build-isolation \
  --no-deps ./python
