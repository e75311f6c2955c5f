#!/usr/bin/env bash
# The families on the real-ground scenarios (photographed ground and clutter, occluders, the
# night fisheye, fast blur, far oblique views, a high hover): `touchdown sim` (the scenario's
# own camera), untracked `detect`, `eval`. One markdown row per family and scenario; a
# `--no-marker` flight of clutter-real counts false positives.
#
#   cargo build --release && scripts/real_scenes_table.sh [BIN] [FRAMES] [FAMILIES] [SCENARIOS]
set -euo pipefail
# shellcheck source=eval_cells.sh
. "$(dirname "$0")/eval_cells.sh"
bin=$(realpath "${1:-target/release/touchdown}")
frames=${2:-45}
families=${3:-square concentric helipad leds}
scenarios=${4:-clutter-real clutter-real:no-marker occlusion-real night-fisheye blur-fast oblique-far hover-real}
tmp=${KEEP_DIR:-$(mktemp -d)}
[ -z "${KEEP_DIR:-}" ] && trap 'rm -rf "$tmp"' EXIT
echo "| family | scenario | TP / FP / FN | recall | position % of range, median | detect ms, median / p90 / max |"
echo "|---|---|---|---|---|---|"
for fam in $families; do
    for spec in $scenarios; do
        scen=${spec%%:*}
        extra=()
        [ "$spec" != "$scen" ] && extra=(--no-marker)
        d="$tmp/$fam-$spec"
        if [ ! -f "$d/gt.jsonl" ]; then
            "$bin" sim --family "$fam" --scenario "$scen" --frames "$frames" "${extra[@]}" -o "$d" >/dev/null
        fi
        "$bin" detect --family "$fam" --side-m "$(side_of "$fam")" --camera "$d/camera.yaml" "$d" \
            -o "$d/det.jsonl" 2>/dev/null || true
        table=$("$bin" eval --gt "$d/gt.jsonl" "$d/det.jsonl")
        recall=$(cell 'precision / recall / F1' | awk -F' / ' '{print $2}')
        echo "| $fam | $spec | $(cell 'TP / FP / FN') | $recall | $(median 'position error % of range') | $(median 'elapsed ms (mean / median / p95)') / $(cell 'elapsed ms (p90 / max)') |"
    done
done
