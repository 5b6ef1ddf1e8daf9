#!/usr/bin/env bash
# Meta-World MT10, state observations, the six policies (docs/metaworld.md): suite_policies.sh on
# metaworld-mt10 with 10 episodes per task and BEAST-ACT's published rows' uniform loss weight.
#   [SEED=S] bash benchmarks/metaworld_mt10.sh [STEPS] [OUT] [POLICY ...]
set -euo pipefail
SUITE=metaworld-mt10 EPISODES=10 BEAST_ACT_EXTRA="${BEAST_ACT_EXTRA-policy.tail_weight=1.0}" \
  exec bash "$(dirname "$0")/suite_policies.sh" "${1:-3000}" "${2:-outputs/metaworld_mt10}" "${@:3}"
