#!/usr/bin/env bash
# The accuracy rows at the top of BENCHMARKS.md: `touchdown demo` (tracked, global640, 90
# frames at 15 fps, seed 1) for every family over every scenario, one markdown row each.
# `sectors` chooses day or night itself (`--mode auto`) with the clock fixed at 23:00, so
# that its rows do not depend on when the script runs: by the brightness alone.
#
#   cargo build --release && [FAMILIES='leds'] scripts/accuracy_table.sh [TOUCHDOWN_BINARY] [SCENARIOS...]
set -euo pipefail
# shellcheck source=eval_cells.sh
. "$(dirname "$0")/eval_cells.sh"
bin=${1:-target/release/touchdown}
shift || true
scenarios=("$@")
if [ ${#scenarios[@]} -eq 0 ]; then
    scenarios=(landing-day dusk oblique hover-moving occlusion night blur clutter empty touchdown)
fi
echo "| family | scenario | TP / FP / FN | position % of range, median | rotation °, median | detector ms, median |"
echo "|---|---|---|---|---|---|"
for fam in ${FAMILIES:-square concentric helipad leds sectors}; do
    extra=()
    if [ "$fam" = sectors ]; then
        extra=(--clock 23:00)
    fi
    for scen in "${scenarios[@]}"; do
        table=$("$bin" demo --family "$fam" --scenario "$scen" --frames 90 --fps 15 "${extra[@]}")
        echo "| $fam | $scen | $(cell 'TP / FP / FN') | $(median 'position error % of range') | $(median 'rotation error deg') | $(median 'elapsed ms (mean / median / p95)') |"
    done
done
