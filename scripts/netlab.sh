#!/usr/bin/env bash
# The two-host network test bed (roofbolter_analysis.netlab), as root:
#   scripts/netlab.sh check                          # which capabilities this kernel has
#   scripts/netlab.sh up --loss 1 --rate 10M         # build a bed, hold it until Ctrl-C
#   scripts/netlab.sh clean                          # remove beds whose owner died
#   scripts/netlab.sh run --loss 5 [run_scenario options]   # a run over the bed
#   scripts/netlab.sh bench [bench_net options]      # the real-time QoS benchmark
# nftables is installed from Debian's packages when missing (apt-get update first).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
if [ "$(id -u)" != 0 ]; then
  echo "netlab: error: the network test bed needs root (network namespaces, veth, nftables)" >&2
  exit 2
fi
if ! command -v nft >/dev/null 2>&1 && [ ! -x /usr/sbin/nft ]; then
  echo "netlab: installing nftables from Debian's packages" >&2
  DEBIAN_FRONTEND=noninteractive apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq nftables >/dev/null
fi
bash "$root/scripts/setup.sh" >&2
# shellcheck disable=SC1091
source "$root/scripts/env.sh"
cmd=${1:-check}
shift || true
case "$cmd" in
  run) exec python -m roofbolter_analysis.launcher --two-hosts "$@" ;;
  bench) exec python -m roofbolter_analysis.bench_net "$@" ;;
  *) exec python -m roofbolter_analysis.netlab "$cmd" "$@" ;;
esac
