#!/usr/bin/env bash
# Set up if needed, then run every test: the packages' unit tests and the node-graph tests.
#   scripts/test.sh            all tests
#   scripts/test.sh -k plant   pytest options pass through
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bash "$root/scripts/setup.sh"
# shellcheck disable=SC1091
source "$root/scripts/env.sh"
cd "$root"
set +e
python -m pytest -q -p no:cacheprovider src/roofbolter_plant/test src/roofbolter_control/test \
  src/roofbolter_analysis/test src/roofbolter_study/test src/roofbolter_ros/test test "$@"
rc=$?
set -e
if [ "$rc" = 5 ]; then
  echo 'test.sh: pytest collected no tests' >&2
fi
exit "$rc"
