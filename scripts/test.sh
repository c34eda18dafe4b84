#!/usr/bin/env bash
# Set up (idempotent) and run the test suite. Extra arguments go to pytest.
# Fails when pytest collects no tests (its exit code 5).
set -euo pipefail
REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)"
VENV="${VENV:-$REPO_ROOT/.venv}"
VENV="$VENV" bash "$REPO_ROOT/scripts/setup_env.sh"
cd "$REPO_ROOT"
# Each test run gets its own DDS domain so parallel runs on one machine do not cross-talk.
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( $$ % 90 + 10 ))}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# Two workers (pytest-xdist): the tests that stream into a node keep to one of them (tests/conftest.py);
# COOPDIFF_TEST_WORKERS=0 runs everything in this process.
set +e
"$VENV/bin/python" -m pytest -n "${COOPDIFF_TEST_WORKERS:-2}" --dist loadgroup "$@"
rc=$?
set -e
if [[ $rc -eq 5 ]]; then
  echo "error: pytest collected no tests" >&2
  exit 1
fi
exit $rc
