#!/usr/bin/env bash
# The lean install: `pip install .` without extras (what a vehicle computer gets) must run
# `fs-ecu run`, and must not have pulled numba, matplotlib or scipy.
set -euo pipefail
cd "$(dirname "$0")/.."
lean=$(mktemp -d)
trap 'rm -rf "$lean"' EXIT
python3 -m venv "$lean/venv"
"$lean/venv/bin/pip" install -q --upgrade pip
"$lean/venv/bin/pip" install -q .
for mod in numba matplotlib scipy; do
  if "$lean/venv/bin/python" -c "import $mod" 2>/dev/null; then
    echo "lean install: $mod is installed without extras" >&2; exit 1
  fi
done
(cd "$lean" && "$lean/venv/bin/fs-ecu" run --interface virtual --channel lean-ci-bus --duration 1)
echo "lean install: fs-ecu run ok without numba, matplotlib, scipy"
