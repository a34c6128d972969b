#!/usr/bin/env bash
# Soak the CI: clone main afresh N times and run .ci/run in each clone, one after the other,
# optionally with one CPU-bound process beside it (--busy), printing pass/fail and wall time per
# run and a summary. Exit 0 only if every run passed.
#
#   scripts/ci_soak.sh N [--busy] [--keep] [--repo PATH] [--branch BRANCH]
#
# Each clone installs its own .venv (as CI does), so the first minute of each run is set-up. Logs
# go to $SOAK_DIR (default: a fresh /tmp/ftx8-soak.XXXX); a failing run's log is kept even
# without --keep, and its last lines are printed.
set -uo pipefail

usage() { sed -n '2,9p' "$0" | sed 's/^# \{0,1\}//'; }

n=""; busy=0; keep=0; branch=main
repo=""
while [ $# -gt 0 ]; do
    case "$1" in
        --busy) busy=1 ;;
        --keep) keep=1 ;;
        --repo) repo="$2"; shift ;;
        --branch) branch="$2"; shift ;;
        -h|--help) usage; exit 0 ;;
        *) if [[ "$1" =~ ^[1-9][0-9]*$ ]] && [ -z "$n" ]; then n="$1"
           else echo "ci_soak.sh: error: unexpected argument '$1' (N must be a positive integer)" >&2; exit 2; fi ;;
    esac
    shift
done
[ -n "$n" ] || { echo "ci_soak.sh: error: give N, the number of runs" >&2; usage >&2; exit 2; }
[ -n "$repo" ] || repo="$(cd "$(dirname "$0")/.." && git rev-parse --show-toplevel)"
git -C "$repo" rev-parse --verify -q "$branch" >/dev/null || {
    echo "ci_soak.sh: error: $repo has no branch '$branch'" >&2; exit 2; }

dir="${SOAK_DIR:-$(mktemp -d /tmp/ftx8-soak.XXXX)}"
mkdir -p "$dir"
busy_pid=""; run_pid=""
cleanup() {
    [ -n "$busy_pid" ] && kill "$busy_pid" 2>/dev/null
    # the running .ci/run is in its own session: stop all of it (make, pytest, its workers, nodes)
    [ -n "$run_pid" ] && kill -TERM -- "-$run_pid" 2>/dev/null && sleep 2 && kill -KILL -- "-$run_pid" 2>/dev/null
    true
}
trap cleanup EXIT
trap 'echo "ci_soak.sh: interrupted" >&2; exit 130' INT TERM
if [ "$busy" = 1 ]; then
    python3 -c 'while True: pass' &
    busy_pid=$!
fi
commit="$(git -C "$repo" rev-parse --short "$branch")"
echo "soak: $n runs of .ci/run on fresh clones of $repo ($branch @ $commit)$([ "$busy" = 1 ] && echo ", one CPU-bound process beside (pid $busy_pid)"); logs in $dir"
pass=0; fail=0; times=()
for i in $(seq 1 "$n"); do
    clone="$dir/run-$i"
    rm -rf "$clone"
    git clone -q --branch "$branch" "$repo" "$clone"
    t0=$(date +%s.%N)
    (cd "$clone" && exec setsid .ci/run) > "$dir/run-$i.log" 2>&1 &
    run_pid=$!
    wait "$run_pid"
    rc=$?
    run_pid=""
    t=$(awk -v a="$(date +%s.%N)" -v b="$t0" 'BEGIN { printf "%.1f", a - b }')
    times+=("$t")
    summary="$(grep -E '^[0-9]+ (passed|failed)|^=+ .*(passed|failed).* in ' "$dir/run-$i.log" | tail -1)"
    if [ "$rc" = 0 ]; then
        pass=$((pass + 1)); printf 'run %2d: PASS  %6.1f s  %s  load %s\n' "$i" "$t" "$summary" "$(cut -d' ' -f1-3 /proc/loadavg)"
        [ "$keep" = 1 ] || rm -rf "$clone"
    else
        fail=$((fail + 1)); printf 'run %2d: FAIL (exit %s)  %6.1f s  %s\n' "$i" "$rc" "$t" "$summary"
        grep -E '^(FAILED|ERROR) ' "$dir/run-$i.log" | sed 's/^/        /'
        rm -rf "$clone/.venv"
    fi
done
sorted=$(printf '%s\n' "${times[@]}" | sort -n)
echo "soak: $pass passed, $fail failed of $n; wall min $(echo "$sorted" | head -1 | xargs printf '%.1f') s," \
     "median $(echo "$sorted" | sed -n "$(( (n + 1) / 2 ))p" | xargs printf '%.1f') s," \
     "max $(echo "$sorted" | tail -1 | xargs printf '%.1f') s"
[ "$fail" = 0 ]
