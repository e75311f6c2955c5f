#!/usr/bin/env bash
# Runs AFL++ campaigns on touchdown's input surfaces (cargo-afl, the stable toolchain) and
# prints one line per target: executions, time, speed, corpus, crashes, hangs. Exits non-zero
# when any target saved a crash or a hang (an input over a second).
#
#   cargo install cargo-afl            # once: builds AFL++ and its runtime for this rustc
#   fuzz/run.sh [SECONDS] [TARGET...]  # default 60 s each, every target
#
# FUZZ_JOBS=N runs N instances of a target at once (AFL's -M main and -S secondaries sharing
# their finds, a core each); the counts are summed over them. FUZZ_OUT=DIR keeps and resumes
# campaigns (one instance's output is DIR/TARGET/default, N instances' DIR/TARGET/main, s1, …).
set -euo pipefail
cd "$(dirname "$0")"
seconds=${1:-60}
shift || true
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=(camera_file attitude_csv pnm_stream eval_files frame_file frame_pixels mavlink_bytes chessboard)
out=${FUZZ_OUT:-$(mktemp -d)}
mkdir -p "$out"
jobs=${FUZZ_JOBS:-1}
[[ "$jobs" =~ ^[1-9][0-9]*$ ]] || { echo "FUZZ_JOBS must be a count of instances, not '$jobs'" >&2; exit 2; }
# AFL_AUTORESUME: a FUZZ_OUT that holds an earlier campaign of a target is resumed (its corpus
# and its counts go on), so a long campaign can be run in parts.
export AFL_SKIP_CPUFREQ=1 AFL_I_DONT_CARE_ABOUT_MISSING_CRASHES=1 AFL_NO_UI=1 AFL_NO_AFFINITY=1 AFL_AUTORESUME=1
cargo afl build --release --quiet
# The inputs campaigns once crashed or hung on (regressions/<target>/), each replayed first on
# this build, overflow checks and debug assertions on (`cargo test` replays them too, in the
# release build); then they seed the campaigns with the seeds.
for t in "${targets[@]}"; do
    mkdir -p "$out/$t.in"
    cp seeds/"$t"/* "$out/$t.in/"
    for f in regressions/"$t"/*; do
        [ -f "$f" ] && [ "$(basename "$f")" != README.md ] || continue
        timeout 10 "target/release/$t" < "$f" > /dev/null 2>&1 \
            || { echo "the regression $f fails again:"; "target/release/$t" < "$f" 2>&1 | head -5; exit 1; }
        cp "$f" "$out/$t.in/regression-$(basename "$f")"
    done
done
status=0
echo "| target | executions | seconds | executions/s | corpus | crashes | hangs |"
echo "|---|---|---|---|---|---|---|"
for t in "${targets[@]}"; do
    # -t 1000: an input taking over a second is a hang.
    if [ "$jobs" = 1 ]; then
        cargo afl fuzz -V "$seconds" -t 1000 -i "$out/$t.in" -o "$out/$t" "target/release/$t" \
            > "$out/$t.log" 2>&1 || { echo "afl-fuzz failed on $t:"; tail -20 "$out/$t.log"; exit 1; }
        instances=(default)
    else
        instances=(main)
        for k in $(seq 1 $((jobs - 1))); do instances+=("s$k"); done
        pids=()
        for name in "${instances[@]}"; do
            role=-S
            [ "$name" = main ] && role=-M
            cargo afl fuzz "$role" "$name" -V "$seconds" -t 1000 -i "$out/$t.in" -o "$out/$t" \
                "target/release/$t" > "$out/$t.$name.log" 2>&1 &
            pids+=($!)
        done
        failed=0
        for k in "${!pids[@]}"; do
            wait "${pids[$k]}" || { echo "afl-fuzz failed on $t (${instances[$k]}):"; tail -20 "$out/$t.${instances[$k]}.log"; failed=1; }
        done
        [ "$failed" = 0 ] || exit 1
    fi
    # Summed over the instances (the time and the corpus are the main instance's).
    sum() { for name in "${instances[@]}"; do awk -F' *: *' -v k="$1" '$1 == k { print $2 }' "$out/$t/$name/fuzzer_stats"; done | awk '{ s += $1 } END { printf "%.0f", s }'; }
    get() { awk -F' *: *' -v k="$1" '$1 == k { print $2 }' "$out/$t/${instances[0]}/fuzzer_stats"; }
    crashes=$(sum saved_crashes)
    hangs=$(sum saved_hangs)
    echo "| $t | $(sum execs_done) | $(get run_time) | $(sum execs_per_sec) | $(get corpus_count) | $crashes | $hangs |"
    if [ "$crashes" != 0 ] || [ "$hangs" != 0 ]; then
        echo "$t: inputs that crash or hang are in $out/$t/*/crashes and hangs" >&2
        status=1
    fi
done
exit $status
