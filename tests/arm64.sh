#!/usr/bin/env bash
# The arm64 package (root): cross-built by launch/package/build.sh --arch arm64 and run under
# qemu-user on this x86_64 machine, it gives the x86_64 build's results bit for bit:
#   (a) its uwbnav launches the default mission (hall-40m, every process an arm64 binary)
#       and reaches the goal;
#   (b) x86_64's uwbnav replays that arm64 recording in lockstep, and `uwbnav diff` finds
#       the replay identical to it;
#   (c) a Monte Carlo campaign shard run by the arm64 uwbnav (its own lanes) writes the same
#       conditions.csv, byte for byte, as the x86_64 scalar loop (--lanes 1).
# Prints the time of the cross-build and of each fact. Needs ./target/release/uwbnav (the
# workspace built); registers qemu-aarch64 with binfmt_misc when it is not (the pipeline's
# processes are started by an arm64 binary, so the kernel must run arm64 binaries itself).
# Called by tests/run.sh; exit 77 when it cannot run here (not root, not x86_64 Debian).
set -euo pipefail
cd "$(dirname "$0")/.."

fail() { echo "tests/arm64.sh: FAIL: $*" >&2; exit 1; }
[ "$(id -u)" -eq 0 ] || { echo "tests/arm64.sh: skipped: needs root (binfmt_misc, Debian packages)"; exit 77; }
[ "$(dpkg --print-architecture 2>/dev/null)" = amd64 ] || { echo "tests/arm64.sh: skipped: cross-builds from amd64 Debian only"; exit 77; }
UWBNAV=./target/release/uwbnav
[ -x "$UWBNAV" ] || fail "no $UWBNAV: build the workspace first (cargo build --release --workspace)"

t=$(mktemp -d)
trap 'rm -rf "$t"' EXIT
D=arm$$
times=()
timed() { # LABEL: the seconds since the last mark, kept for the closing line
  times+=("$1 $((SECONDS - mark)) s")
  echo "   $1: $((SECONDS - mark)) s"
  mark=$SECONDS
}

echo "== arm64: qemu-user and binfmt_misc"
if ! command -v qemu-aarch64 >/dev/null || [ ! -f /usr/lib/binfmt.d/qemu-aarch64.conf ]; then
  { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq qemu-user qemu-user-binfmt; } >/dev/null \
    || fail "cannot install qemu-user and qemu-user-binfmt"
fi
if [ ! -e /proc/sys/fs/binfmt_misc/qemu-aarch64 ]; then
  [ -e /proc/sys/fs/binfmt_misc/register ] || mount -t binfmt_misc binfmt_misc /proc/sys/fs/binfmt_misc \
    || fail "cannot mount binfmt_misc on /proc/sys/fs/binfmt_misc"
  cat /usr/lib/binfmt.d/qemu-aarch64.conf >/proc/sys/fs/binfmt_misc/register \
    || fail "cannot register qemu-aarch64 with binfmt_misc"
  [ -e /proc/sys/fs/binfmt_misc/qemu-aarch64 ] || fail "qemu-aarch64 is not registered with binfmt_misc"
fi
# where qemu finds the arm64 dynamic loader and C library (Debian's libc6-arm64-cross)
export QEMU_LD_PREFIX=/usr/aarch64-linux-gnu

echo "== arm64: bash launch/package/build.sh --arch arm64"
mark=$SECONDS
bash launch/package/build.sh --arch arm64 >"$t/build.out" 2>&1 || { tail -n 30 "$t/build.out"; fail "the arm64 package build failed"; }
deb=$(grep -oE '/[^ ]+_arm64\.deb' "$t/build.out" | tail -n1)
[ -f "$deb" ] || fail "build.sh named no arm64 .deb: $(tail -n1 "$t/build.out")"
echo "   $(tail -n1 "$t/build.out" | sed 's/^== //')"
timed "cross-build and package"
dpkg-deb -x "$deb" "$t/root" || fail "cannot unpack $deb"
A=$t/root/usr/bin/uwbnav
file "$A" | grep -q 'ARM aarch64' || fail "$A is not an arm64 binary: $(file -b "$A")"
for f in "$t/root/usr/lib/uwbnav/"*; do
  file "$f" | grep -q 'ARM aarch64' || fail "$f is not an arm64 binary: $(file -b "$f")"
done
"$A" --version >"$t/v.out" 2>&1 || fail "the arm64 uwbnav does not run under qemu: $(tail -n1 "$t/v.out")"
lf=$t/root/usr/share/uwbnav/launch/hall-40m.toml
jget() { python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(eval(sys.argv[2]))" "$1" "$2"; }

echo "== arm64 (a): the arm64 uwbnav launches hall-40m under qemu and reaches the goal"
timeout 600 "$A" launch "$lf" --time-scale 10 --domain "$D" --record "$t/arm.mcap" --summary-json "$t/s.json" \
  >"$t/launch.out" 2>&1 || { tail -n 30 "$t/launch.out"; fail "the arm64 launch under qemu failed"; }
[ "$(jget "$t/s.json" "d['goal_reached']")" = True ] || fail "the arm64 launch did not reach its goal: $(jget "$t/s.json" "d['ended']")"
echo "   $(grep -E '^ended' "$t/launch.out")"
timed "(a) arm64 launch"

echo "== arm64 (b): x86_64 replays the arm64 recording in lockstep, identically"
timeout 300 "$UWBNAV" replay "$t/arm.mcap" --lockstep --domain "${D}x" --record "$t/x86.mcap" >"$t/replay.out" 2>&1 \
  || { tail -n 30 "$t/replay.out"; fail "x86_64 replay of the arm64 recording failed"; }
"$UWBNAV" diff "$t/arm.mcap" "$t/x86.mcap" >"$t/diff.out" 2>&1 \
  || { tail -n 30 "$t/diff.out"; fail "the arm64 recording replayed on x86_64 differs (uwbnav diff)"; }
echo "   $(tail -n1 "$t/diff.out")"
timed "(b) x86_64 lockstep replay and diff"

echo "== arm64 (c): a campaign shard, arm64 lanes against the x86_64 scalar loop"
campaign=(montecarlo launch/campaigns/alpha-exp.toml --shard 0/200 --runs 40 --no-plots)
timeout 1200 "$A" "${campaign[@]}" --out "$t/mca" >"$t/mca.out" 2>&1 \
  || { tail -n 30 "$t/mca.out"; fail "the arm64 campaign shard failed"; }
timed "(c) arm64 campaign shard"
"$UWBNAV" "${campaign[@]}" --lanes 1 --out "$t/mcx" >"$t/mcx.out" 2>&1 \
  || { tail -n 30 "$t/mcx.out"; fail "the x86_64 campaign shard failed"; }
cmp "$t/mca/conditions.csv" "$t/mcx/conditions.csv" \
  || fail "alpha-exp shard 0/200: conditions.csv of arm64 (lanes $(jget "$t/mca/meta.json" "d.get('lanes')")) and of the x86_64 scalar loop differ"
echo "   conditions.csv identical (arm64 lanes $(jget "$t/mca/meta.json" "d.get('lanes')"), x86_64 lanes 1)"
timed "(c) x86_64 campaign shard and cmp"

summary=$(printf '%s, ' "${times[@]}")
echo "== arm64: passed (${summary%, })"
