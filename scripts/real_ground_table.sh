#!/usr/bin/env bash
# Detection over real ground photographs (../shared/data/ground/), gray, RGB and the raw RGGB
# mosaic: `touchdown sim --ground-photo` flights, untracked `detect` (`--bayer RGGB` for the
# mosaic), `eval`. One markdown row per family, photo and colour.
#
#   cargo build --release && scripts/real_ground_table.sh [BIN] [SCENARIO] [FRAMES]
set -euo pipefail
# shellcheck source=eval_cells.sh
. "$(dirname "$0")/eval_cells.sh"
bin=$(realpath "${1:-target/release/touchdown}")
scen=${2:-landing-day}
frames=${3:-45}
ground=$(dirname "$0")/../../shared/data/ground
photos=("gimp_rock.png 0.005" "gimp_brick.png 0.005" "mate_garden.jpg 0.01" "mate_dune.jpg 0.01")
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
echo "| family | ground | colour | TP / FP / FN | position % of range, median | rotation °, median | detect ms, median |"
echo "|---|---|---|---|---|---|---|"
for fam in ${FAMILIES:-square concentric helipad leds}; do
    for p in "${photos[@]}"; do
        set -- $p
        for color in gray rgb bayer; do
            d="$tmp/$fam-$1-$color"
            "$bin" sim --family "$fam" --scenario "$scen" --frames "$frames" --color "$color" \
                --ground-photo "$ground/$1" --ground-m-per-px "$2" -o "$d" >/dev/null
            extra=()
            [ "$color" = bayer ] && extra=(--bayer RGGB)
            "$bin" detect --family "$fam" --side-m "$(side_of "$fam")" --camera "$d/camera.yaml" "${extra[@]}" \
                "$d" -o "$d/det.jsonl" 2>/dev/null || true
            table=$("$bin" eval --gt "$d/gt.jsonl" "$d/det.jsonl")
            echo "| $fam | $1 | $color | $(cell 'TP / FP / FN') | $(median 'position error % of range') | $(median 'rotation error deg') | $(median 'elapsed ms (mean / median / p95)') |"
        done
    done
done
