#!/usr/bin/env bash
# Set up if needed, then run the verdict campaign (studies/verdict.yaml) through a Dask
# LocalCluster on this machine's cores. Finished runs are cached: running it again (after an
# interruption) only runs what is missing.
#   scripts/verdict.sh                        -> runs/verdict/ (runs.csv, verdict.json, verdict.md)
#   scripts/verdict.sh --workers 2            options pass through to `verdict`
#   SPEC=studies/verdict-smoke.yaml VERDICT_OUT=runs/verdict-smoke scripts/verdict.sh
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bash "$root/scripts/setup.sh"
# shellcheck disable=SC1091
source "$root/scripts/env.sh"
cd "$root"
verdict "${SPEC:-studies/verdict.yaml}" --out "${VERDICT_OUT:-runs/verdict}" "$@"
