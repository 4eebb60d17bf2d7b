#!/usr/bin/env bash
# Set-up and the whole test suite: installs the peers if missing, then runs every test.
# The test binaries are single-threaded simulations for the most part, so they run in two
# lanes (one per core of the reference machine); each lane's output is printed when it ends,
# and the suite fails if either lane fails. FRESHDEM_TEST_LANES=1 runs them one after another
# (plain `cargo test --release --no-fail-fast`).
set -euo pipefail
cd "$(dirname "$0")/.."
[ -f "$HOME/.cargo/env" ] && . "$HOME/.cargo/env"
bash scripts/install-peers.sh

if [ "${FRESHDEM_TEST_LANES:-2}" = "1" ]; then
  exec cargo test --release --no-fail-fast
fi

cargo test --release --no-run
# lane B: the longest integration tests (about half of the suite's time, measured);
# lane A: everything else, including any test file added later
lane_b=(peers_bonded_funnel peers_clump_funnel aging gate)
lane_a=()
for f in tests/*.rs; do
  t=$(basename "$f" .rs)
  if [[ ! " ${lane_b[*]} " =~ " $t " ]]; then lane_a+=("$t"); fi
done
args() { for t in "$@"; do printf -- '--test %s ' "$t"; done; }

logs=$(mktemp -d)
# shellcheck disable=SC2046
( cargo test --release --no-fail-fast --lib --bins --examples $(args "${lane_a[@]}") \
    && cargo test --release --doc \
    && RUSTDOCFLAGS="-D warnings" cargo doc --release --no-deps ) > "$logs/a.log" 2>&1 &
pid_a=$!
# shellcheck disable=SC2046
cargo test --release --no-fail-fast $(args "${lane_b[@]}") > "$logs/b.log" 2>&1 &
pid_b=$!
rc_a=0; wait "$pid_a" || rc_a=$?
rc_b=0; wait "$pid_b" || rc_b=$?
echo "===== lane A: ${lane_a[*]} (and unit, example and doc tests, the docs built with warnings as errors): exit $rc_a"
cat "$logs/a.log"
echo "===== lane B: ${lane_b[*]}: exit $rc_b"
cat "$logs/b.log"
if [ "$rc_a" -ne 0 ] || [ "$rc_b" -ne 0 ]; then
  echo "test suite FAILED (lane A exit $rc_a, lane B exit $rc_b)" >&2
  exit 1
fi
echo "test suite passed"
