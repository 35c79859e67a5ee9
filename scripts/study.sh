#!/usr/bin/env bash
# Set up if needed, then run the default Monte Carlo study and write its report:
# studies/default.yaml (the nine controllers, the default scenario, 200 sampled plants each,
# every controller designed on the nominal plant) through a Dask LocalCluster on this
# machine's cores, then `study_report` on the result.  Finished runs are cached: running it
# again only runs what is missing.
#   scripts/study.sh                          -> runs/study-default/ (runs.csv, runs.json, report)
#   scripts/study.sh --workers 4              options pass through to `study`
#   scripts/study.sh --scheduler tcp://HOST:PORT
#   SPEC=studies/smoke.yaml STUDY_OUT=runs/smoke scripts/study.sh
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bash "$root/scripts/setup.sh"
# shellcheck disable=SC1091
source "$root/scripts/env.sh"
cd "$root"
spec=${SPEC:-studies/default.yaml}
out=${STUDY_OUT:-runs/study-default}
study "$spec" --out "$out" "$@"
study_report "$out"
