#!/usr/bin/env bash
# Records every family's detections on a set of demo flights, for diffing a change to a shared
# stage against the commit before it (DEVELOPERS: "demo --keep, diffed").
#
#   scripts/keep_check.sh TOUCHDOWN_BINARY OUT_DIR [FRAMES]
#   diff -r OLD_DIR NEW_DIR     # identical but for the stripped timings
#
# Per flight it keeps the tracked demo's detections.jsonl and an untracked `detect` over the same
# frames, both with `elapsed_ms` removed, and the demo's table; the frames are deleted.
set -euo pipefail
bin=$(realpath "$1"); out=$2; frames=${3:-60}
mkdir -p "$out"
strip() { sed -E 's/"source":"[^"]*",//; s/"elapsed_ms":[-0-9.e]+,?//' "$1"; }
run() {
    local fam=$1 preset=$2 scen=$3
    local d="$out/$fam-$preset-$scen" tmp
    tmp=$(mktemp -d)
    mkdir -p "$d"
    "$bin" demo --family "$fam" --camera-preset "$preset" --scenario "$scen" --frames "$frames" \
        --keep "$tmp" | grep '^|' | grep -v elapsed > "$d/table.txt" || true
    strip "$tmp/detections.jsonl" > "$d/tracked.jsonl"
    "$bin" detect --family "$fam" --side-m 1 --camera "$tmp/camera.yaml" "$tmp"/frame_*.png -o "$tmp/untracked.jsonl" 2>/dev/null
    strip "$tmp/untracked.jsonl" > "$d/untracked.jsonl"
    rm -rf "$tmp"
}
for fam in square concentric helipad; do
    for scen in landing-day dusk oblique empty hover-moving occlusion night clutter blur touchdown; do
        run "$fam" global640 "$scen"
    done
    for scen in landing-day blur oblique night; do
        run "$fam" phantom720 "$scen"
    done
done
