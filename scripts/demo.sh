#!/usr/bin/env bash
# Set up (idempotent) and run the main job on the embedded default.
set -euo pipefail
REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)"
VENV="${VENV:-$REPO_ROOT/.venv}"
VENV="$VENV" bash "$REPO_ROOT/scripts/setup_env.sh"
cd "$REPO_ROOT"
exec "$VENV/bin/coopdiff-demo" "$@"
