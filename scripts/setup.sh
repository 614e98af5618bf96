#!/usr/bin/env bash
# Installs what the build and the tests need beyond cargo, from the package registries only,
# into .tools/ inside the checkout. Idempotent: a second run does nothing.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
tools="$root/.tools"
mkdir -p "$tools"

# Python with pyarrow: the tests and CI read the Parquet shards back with a real reader.
venv="$tools/venv"
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c 'import pyarrow' 2>/dev/null; then
  echo "setup: creating $venv with pyarrow" >&2
  python3 -m venv "$venv"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$root/scripts/requirements.txt"
fi
