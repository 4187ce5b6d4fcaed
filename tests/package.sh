#!/usr/bin/env bash
# The Debian package (launch/package/), on this machine (root): it builds; it holds the
# binaries (stripped), the launch files, the campaigns beside them, the unit, and nothing in
# /etc; it installs, making the system user uwbnav; the unit verifies; the installed uwbnav runs
# a mission as uwbnav from /, and the unit's own command line (its ExecStart, environment and
# working directory, without systemd) records under /var/lib/uwbnav, gets its real-time
# settings from the unit's limits alone, and ends cleanly on SIGTERM (exit 130, no process
# left); `dpkg -r` leaves no file of the package, `dpkg -P` no user and no /var/lib/uwbnav.
# Called by tests/run.sh; exit 77 when it cannot run here (not root, no dpkg).
set -euo pipefail
cd "$(dirname "$0")/.."

fail() { echo "tests/package.sh: FAIL: $*" >&2; exit 1; }
[ "$(id -u)" -eq 0 ] || { echo "tests/package.sh: skipped: needs root (dpkg -i, the uwbnav user)"; exit 77; }
command -v dpkg >/dev/null || { echo "tests/package.sh: skipped: no dpkg here"; exit 77; }
installed() { dpkg-query -W -f='${Status}' uwbnav 2>/dev/null | grep -qE 'ok installed|config-files|half'; }
if installed; then
  fail "the uwbnav package is already on this machine ($(dpkg-query -W -f='${Version} ${Status}' uwbnav)): this test installs and purges its own; remove it first (dpkg -P uwbnav)"
fi

t=$(mktemp -d)
chmod 755 "$t"
launcher=""
cleanup() {
  # a launch this test left running (it failed midway): its processes, all of the user uwbnav
  if [ -n "$launcher" ] && id uwbnav >/dev/null 2>&1; then
    pgrep -u uwbnav | xargs -r kill -KILL 2>/dev/null || true
  fi
  dpkg -P uwbnav >/dev/null 2>&1 || true
  rm -rf "$t" /run/uwbnav-pkgtest
}
trap cleanup EXIT
step() { echo "== package: $*"; }

step "bash launch/package/build.sh"
s=$SECONDS
bash launch/package/build.sh >"$t/build.out" 2>&1 || { tail -n 20 "$t/build.out"; fail "building the package failed"; }
deb=$(grep -oE '/[^ ]+\.deb' "$t/build.out" | tail -n1)
[ -f "$deb" ] || fail "build.sh named no .deb: $(tail -n1 "$t/build.out")"
echo "   $(tail -n1 "$t/build.out" | sed 's/^== //') in $((SECONDS - s)) s"

step "what the package holds"
dpkg-deb -c "$deb" | awk '{print $NF}' | sed 's|^\./|/|' >"$t/contents"
has() { grep -qx "$1" "$t/contents" || fail "the package holds no $1"; }
has /usr/bin/uwbnav
has /usr/lib/systemd/system/uwbnav@.service
has /usr/share/uwbnav/foxglove-layout.json
has /usr/share/doc/uwbnav/README.md
has /usr/share/doc/uwbnav/examples/99-uwbnav-serial.rules
for b in $(cargo metadata --no-deps --format-version 1 | python3 -c '
import json, sys
d = json.load(sys.stdin)
ws = set(d["workspace_members"])
print(" ".join(t["name"] for p in d["packages"] if p["id"] in ws
               for t in p["targets"] if "bin" in t["kind"] and t["name"] != "uwbnav"))'); do
  has "/usr/lib/uwbnav/$b"
done
for f in launch/*.toml; do
  [ "$(basename "$f")" = Cargo.toml ] || has "/usr/share/uwbnav/launch/$(basename "$f")"
done
for f in launch/campaigns/*.toml; do has "/usr/share/uwbnav/launch/campaigns/$(basename "$f")"; done
! grep -q '^/etc/' "$t/contents" || fail "the package ships files in /etc (conffiles dpkg -r would keep): $(grep '^/etc/' "$t/contents" | tr '\n' ' ')"
dpkg-deb --field "$deb" Depends | grep -q 'libc6 (>=' || fail "Depends names no libc6: $(dpkg-deb --field "$deb" Depends)"
dpkg-deb -x "$deb" "$t/x"
for f in "$t/x/usr/bin/uwbnav" "$t/x/usr/lib/uwbnav/"*; do
  file "$f" | grep -q ', stripped' || fail "$(basename "$f") is not stripped: $(file -b "$f")"
done
echo "   $(grep -c . "$t/contents") entries, $(ls "$t/x/usr/lib/uwbnav" | wc -l) process binaries, Depends: $(dpkg-deb --field "$deb" Depends)"

step "dpkg -i"
dpkg -i "$deb" >"$t/i.out" 2>&1 || { cat "$t/i.out"; fail "dpkg -i failed"; }
[ -x /usr/bin/uwbnav ] || fail "no /usr/bin/uwbnav after dpkg -i"
version=$(dpkg-deb --field "$deb" Version)
/usr/bin/uwbnav --version | grep -qF "$version" || fail "/usr/bin/uwbnav --version says $(/usr/bin/uwbnav --version), not $version"
id uwbnav >/dev/null 2>&1 || fail "no uwbnav user after dpkg -i"
id -nG uwbnav | tr ' ' '\n' | grep -qx dialout || fail "the uwbnav user is not in group dialout: $(id uwbnav)"
[ "$(getent passwd uwbnav | cut -d: -f7)" = /usr/sbin/nologin ] || fail "the uwbnav user has a login shell: $(getent passwd uwbnav)"
[ "$(stat -c %U /var/lib/uwbnav)" = uwbnav ] || fail "/var/lib/uwbnav is not the uwbnav user's"
dpkg -i "$deb" >"$t/i2.out" 2>&1 || { cat "$t/i2.out"; fail "dpkg -i over the installed package (postinst run again) failed"; }
dpkg -L uwbnav >"$t/listed"
# an installed campaign finds its base launch file (../symmetric-10m.toml) beside it
/usr/bin/uwbnav montecarlo /usr/share/uwbnav/launch/campaigns/alpha-exp.toml --shard 0/200 --runs 4 --no-plots \
  --out "$t/mc" >"$t/mc.out" 2>&1 || { tail -n 20 "$t/mc.out"; fail "the installed campaign alpha-exp.toml failed"; }
[ -s "$t/mc/conditions.csv" ] || fail "the installed campaign wrote no conditions.csv"

step "systemd-analyze verify the installed unit"
unit=/usr/lib/systemd/system/uwbnav@.service
if command -v systemd-analyze >/dev/null; then
  systemd-analyze verify "$unit" >"$t/verify.out" 2>&1 || { cat "$t/verify.out"; fail "systemd-analyze verify $unit failed"; }
  [ ! -s "$t/verify.out" ] || { cat "$t/verify.out"; fail "systemd-analyze verify $unit warns"; }
else
  fail "no systemd-analyze (Debian package systemd; tests/setup.sh installs it)"
fi

step "the installed uwbnav, as uwbnav, from /: hall-40m to its goal"
install -d -o uwbnav -m 0755 "$t/u"
(cd / && timeout 120 runuser -u uwbnav -- /usr/bin/uwbnav launch /usr/share/uwbnav/launch/hall-40m.toml \
  --time-scale 10 --domain "pkg$$" --no-record --summary-json "$t/u/s.json") >"$t/l.out" 2>&1 \
  || { tail -n 20 "$t/l.out"; fail "the installed uwbnav, run as uwbnav, failed"; }
jget() { python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(eval(sys.argv[2]))" "$1" "$2"; }
[ "$(jget "$t/u/s.json" "d['goal_reached']")" = True ] || fail "the installed launch did not reach its goal: $(jget "$t/u/s.json" "d['ended']")"

# the unit's command line, as systemd would run it for the instance NAME: its ExecStart with
# the unit's variables, as uwbnav, in its working directory, with its runtime directory and
# its limits (not systemd itself: it may not run here)
unit_run() { # NAME LAUNCH_ARGS...
  local name=$1
  shift
  local exec
  exec=$(sed -n 's/^ExecStart=//p' "$unit")
  exec=${exec//'${UWBNAV_LAUNCH_DIR}'/$(sed -n 's/^Environment=UWBNAV_LAUNCH_DIR=//p' "$unit")}
  exec=${exec//'%i'/$name}
  exec=${exec//'$UWBNAV_LAUNCH_ARGS'/}
  rm -rf /run/uwbnav-pkgtest
  install -d -o uwbnav -g uwbnav -m 0700 /run/uwbnav-pkgtest
  cd "$(sed -n 's/^WorkingDirectory=//p' "$unit")"
  umask "$(sed -n 's/^UMask=//p' "$unit")"
  # shellcheck disable=SC2086 # the unit's command line, split at spaces as systemd splits it
  exec "${limits[@]}" runuser -u uwbnav -- env UWBNAV_RUNTIME_DIR=/run/uwbnav-pkgtest ${RUST_LOG:+RUST_LOG=$RUST_LOG} $exec "$@"
}
# the unit's limits, where this machine lets root raise them (a container without
# CAP_SYS_RESOURCE does not: there the real-time check below is left out)
limits=(prlimit --rtprio="$(sed -n 's/^LimitRTPRIO=//p' "$unit")"
  --memlock="$(sed -n 's/^LimitMEMLOCK=//p' "$unit" | sed 's/infinity/unlimited/')")
no_limits=""
if ! "${limits[@]}" true 2>"$t/prlimit.out"; then
  no_limits=$(head -n1 "$t/prlimit.out")
  limits=()
fi
grep -q '^ExecStart=/usr/bin/uwbnav launch ${UWBNAV_LAUNCH_DIR}/%i.toml' "$unit" \
  || fail "the unit's ExecStart is not the one this test knows: $(grep '^ExecStart=' "$unit")"
# every shipped launch file is an instance of the unit as it is named: its name a domain too
mkdir -p "$t/units"
for f in /usr/share/uwbnav/launch/*.toml; do
  n=$(basename "$f" .toml)
  [[ "$n" =~ ^[A-Za-z0-9_-]{1,40}$ ]] || fail "launch file $f: uwbnav@$n would name the domain $n, which takes 1 to 40 letters, digits, - or _"
  cp "$unit" "$t/units/uwbnav@$n.service"
done
(cd "$t/units" && systemd-analyze verify ./*.service) >"$t/verify-instances.out" 2>&1 \
  || { cat "$t/verify-instances.out"; fail "systemd-analyze verify of the unit's instances failed"; }
[ ! -s "$t/verify-instances.out" ] || { cat "$t/verify-instances.out"; fail "systemd-analyze verify of the unit's instances warns"; }

step "the unit's command line: a recording under /var/lib/uwbnav, real time from the unit's limits"
# hall-40m with the estimator at SCHED_FIFO priority 10 and mlockall, as a launch file of the
# admin's own asks
[ -z "$no_limits" ] || echo "   (the unit's limits cannot be raised here: $no_limits; the real-time check is left out)"
mkdir -p "$t/rt"
cp /usr/share/uwbnav/launch/hall-40m.toml "$t/rt/"
cat >>"$t/rt/hall-40m.toml" <<'EOF'

[pipeline.obf_estimator]
priority = 10
mlockall = true
EOF
chmod -R a+rX "$t/rt"
(unit_run hall-40m --time-scale 10 --summary-json "$t/u/unit.json") >"$t/unit.out" 2>&1 \
  || { tail -n 20 "$t/unit.out"; fail "the unit's command line failed"; }
[ "$(jget "$t/u/unit.json" "d['goal_reached']")" = True ] || fail "the unit's run did not reach its goal"
rec=$(jget "$t/u/unit.json" "d['recording']")
case "$rec" in runs/hall-40m-*.mcap) ;; *) fail "the unit's run recorded to '$rec', not runs/hall-40m-<date>-<time>.mcap" ;; esac
[ -f "/var/lib/uwbnav/$rec" ] || fail "no /var/lib/uwbnav/$rec"
[ "$(stat -c %U "/var/lib/uwbnav/$rec")" = uwbnav ] || fail "/var/lib/uwbnav/$rec is not uwbnav's"
[ $((8#$(stat -c %a "/var/lib/uwbnav/$rec") & 8#007)) -eq 0 ] || fail "/var/lib/uwbnav/$rec is readable by everyone (mode $(stat -c %a "/var/lib/uwbnav/$rec"))"
/usr/bin/uwbnav info "/var/lib/uwbnav/$rec" >"$t/info.out" 2>&1 || { cat "$t/info.out"; fail "uwbnav info /var/lib/uwbnav/$rec failed"; }
# the launch file of the admin's own, through the unit's variables
sed "s|^Environment=UWBNAV_LAUNCH_DIR=.*|Environment=UWBNAV_LAUNCH_DIR=$t/rt|" "$unit" >"$t/rt.service"
(unit=$t/rt.service RUST_LOG=info; unit_run hall-40m --time-scale 10 --no-record --summary-json "$t/u/rt.json") >"$t/rt.out" 2>&1 \
  || { tail -n 20 "$t/rt.out"; fail "the unit's command line on a launch file with real-time settings failed"; }
if [ ${#limits[@]} -gt 0 ]; then
  grep -q 'obf-estimator: real-time settings: mlockall, SCHED_FIFO 10' "$t/rt.out" \
    || { grep -iE 'real-time|running without' "$t/rt.out"; fail "the estimator did not get SCHED_FIFO 10 and mlockall from the unit's limits alone"; }
  ! grep -q 'running without' "$t/rt.out" || fail "a process was refused its real-time settings: $(grep 'running without' "$t/rt.out")"
fi

step "the unit's command line ends cleanly on SIGTERM (systemctl stop): exit 130, nothing left"
(unit_run hall-40m --no-record --summary-json "$t/u/term.json") >"$t/term.out" 2>&1 &
launcher=$!
sleep 5
pkill -TERM -u uwbnav -x uwbnav || fail "no uwbnav launcher of the user uwbnav running 5 s after its start: $(tail -n3 "$t/term.out")"
s=$SECONDS rc=0
wait "$launcher" || rc=$?
launcher=""
[ "$rc" -eq 130 ] || { tail -n 20 "$t/term.out"; fail "SIGTERM ended the launch with exit $rc, not 130 (the unit's SuccessExitStatus)"; }
[ $((SECONDS - s)) -le 30 ] || fail "the launch took $((SECONDS - s)) s to stop, more than the unit's TimeoutStopSec"
[ "$(jget "$t/u/term.json" "d['ended']")" = interrupted ] || fail "the SIGTERMed launch's summary says $(jget "$t/u/term.json" "d['ended']")"
sleep 0.5
! pgrep -u uwbnav >/dev/null || fail "processes of uwbnav left after the launcher's SIGTERM (KillMode=mixed needs none): $(pgrep -a -u uwbnav | tr '\n' ' ')"
echo "   stopped in $((SECONDS - s)) s"

step "dpkg -r leaves no file of the package"
dpkg -r uwbnav >"$t/r.out" 2>&1 || { cat "$t/r.out"; fail "dpkg -r uwbnav failed"; }
left=()
while read -r p; do
  [ -e "$p" ] || [ -L "$p" ] || continue
  [ -d "$p" ] && [ ! -L "$p" ] && continue # a directory other packages share (/usr/bin)
  left+=("$p")
done <"$t/listed"
[ ${#left[@]} -eq 0 ] || fail "dpkg -r left files of the package: ${left[*]}"
for d in /usr/lib/uwbnav /usr/share/uwbnav /usr/share/doc/uwbnav; do
  [ ! -e "$d" ] || fail "dpkg -r left $d: $(find "$d" | head -n3 | tr '\n' ' ')"
done
id uwbnav >/dev/null 2>&1 || fail "dpkg -r removed the uwbnav user (only a purge does)"

step "dpkg -P removes the user and /var/lib/uwbnav"
dpkg -P uwbnav >"$t/p.out" 2>&1 || { cat "$t/p.out"; fail "dpkg -P uwbnav failed"; }
! id uwbnav >/dev/null 2>&1 || fail "dpkg -P left the uwbnav user"
! getent group uwbnav >/dev/null || fail "dpkg -P left the uwbnav group"
[ ! -e /var/lib/uwbnav ] || fail "dpkg -P left /var/lib/uwbnav"
! installed || fail "dpkg still knows uwbnav after dpkg -P: $(dpkg-query -W -f='${Status}' uwbnav)"
echo "== package: passed (build, contents, install, unit, missions as uwbnav, SIGTERM, removal, purge)"
