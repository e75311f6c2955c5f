#!/usr/bin/env bash
# A stand-in for ffmpeg reading a V4L2 camera (tests/run_safety.rs, through TOUCHDOWN_FFMPEG):
# ignores its arguments and writes the binary PGM frames of $FAKE_FRAMES (a folder, in name
# order) to stdout at about $FAKE_FPS frames per second, each $FAKE_REPEAT times in a row (a
# grabber or ffmpeg's constant-frame-rate output repeating a frame), then stays silent for
# $FAKE_STALL_S seconds (a stalled camera) and exits.
set -u
fps=${FAKE_FPS:-30}
repeat=${FAKE_REPEAT:-1}
period=$(awk -v f="$fps" 'BEGIN { printf "%.4f", 1 / f }')
for f in "$FAKE_FRAMES"/*.pgm; do
    for _ in $(seq "$repeat"); do
        cat "$f" || exit 1
        sleep "$period"
    done
done
# exec: the silence is this process itself, as a stalled ffmpeg would be (a kill ends it).
exec sleep "${FAKE_STALL_S:-0}"
