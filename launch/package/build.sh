#!/usr/bin/env bash
# Build the Debian package of uwbnav: target/debian/uwbnav_<version>_<arch>.deb.
# The manual: launch/package/README.md.
set -euo pipefail

usage() {
  cat <<'EOF'
Usage: bash launch/package/build.sh [--arch amd64|arm64]

Builds every binary of the workspace in release mode (and the Humble ROS 2 bridge, a build
of its own), strips them and packs them with dpkg-deb into
target/debian/uwbnav_<version>_<arch>.deb:

  /usr/bin/uwbnav                          the command
  /usr/lib/uwbnav/                         the process binaries it starts
  /usr/share/uwbnav/launch/*.toml          the launch files
  /usr/share/uwbnav/launch/campaigns/      the Monte Carlo campaigns (their `base` is ../)
  /usr/share/uwbnav/foxglove-layout.json   the Foxglove layout
  /usr/lib/systemd/system/uwbnav@.service  one pipeline per launch file: uwbnav@NAME
  /usr/share/doc/uwbnav/                   the manual, examples/ (udev rule, /etc/default/uwbnav)

Options:
  --arch amd64|arm64  the package's architecture (default: this machine's, from dpkg).
                      arm64 on an amd64 machine cross-builds for aarch64-unknown-linux-gnu
                      with Debian's gcc-aarch64-linux-gnu, in its own target directory
                      (target/cross), never touching target/release.
  -h, --help          this help

Run as root with apt-get at hand, it installs the Debian packages and the rustup target it
needs; otherwise it names them. Exit 0 with the package built, 1 when a step fails, 2 on a bad
argument.
EOF
}

die() { echo "build.sh: $*" >&2; exit 1; }
bad_usage() { echo "build.sh: $*" >&2; echo "Try: bash launch/package/build.sh --help" >&2; exit 2; }

arch=""
while [ $# -gt 0 ]; do
  case "$1" in
    --arch)
      [ $# -ge 2 ] || bad_usage "--arch needs a value: amd64 or arm64"
      arch=$2
      shift 2
      ;;
    --arch=*)
      arch=${1#--arch=}
      shift
      ;;
    -h | --help)
      usage
      exit 0
      ;;
    *) bad_usage "unknown argument '$1'" ;;
  esac
done

command -v dpkg >/dev/null || die "no dpkg here: the package is built with Debian's dpkg-deb"
host=$(dpkg --print-architecture)
arch=${arch:-$host}
case "$arch" in
  amd64 | arm64) ;;
  *) bad_usage "unknown --arch '$arch': amd64 or arm64" ;;
esac
case "$host/$arch" in
  amd64/amd64 | arm64/arm64) cross="" ;;
  amd64/arm64) cross=aarch64-unknown-linux-gnu ;;
  *) die "cannot build an $arch package on an $host machine (cross-builds: amd64 to arm64 only)" ;;
esac

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
cd "$root"
umask 022

# what the build needs: commands, and the Debian packages that bring them
tools=(python3:python3 dpkg-deb:dpkg objdump:binutils strip:binutils)
if [ -n "$cross" ]; then
  tools+=(aarch64-linux-gnu-gcc:gcc-aarch64-linux-gnu aarch64-linux-gnu-strip:binutils-aarch64-linux-gnu
    aarch64-linux-gnu-objdump:binutils-aarch64-linux-gnu)
fi
missing=()
for t in "${tools[@]}"; do
  command -v "${t%%:*}" >/dev/null || missing+=("${t#*:}")
done
# the C library the cross linker links against
[ -z "$cross" ] || [ -f /usr/aarch64-linux-gnu/include/stdio.h ] || missing+=(libc6-dev-arm64-cross)
if [ ${#missing[@]} -gt 0 ]; then
  mapfile -t missing < <(printf '%s\n' "${missing[@]}" | sort -u)
  if [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null; then
    echo "== installing ${missing[*]} (Debian packages the package build needs)"
    { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}"; } >/dev/null \
      || die "apt-get could not install ${missing[*]}"
  else
    die "missing Debian packages: ${missing[*]}; install them: sudo apt-get install ${missing[*]}"
  fi
fi
command -v cargo >/dev/null || die "no cargo here: install the Rust toolchain (https://rustup.rs)"
if [ -n "$cross" ] && ! rustup target list --installed 2>/dev/null | grep -qx "$cross"; then
  command -v rustup >/dev/null || die "no rustup here: install the Rust standard library for $cross"
  echo "== rustup target add $cross"
  rustup target add "$cross" >/dev/null || die "rustup could not add the target $cross"
fi

# the workspace's binaries and version, from cargo's own account
meta=$(cargo metadata --no-deps --format-version 1) || die "cargo metadata failed"
read -r version bins < <(python3 -c '
import json, sys
d = json.loads(sys.stdin.read())
members = set(d["workspace_members"])
version, bins = None, set()
for p in d["packages"]:
    if p["id"] not in members:
        continue
    if p["name"] == "uwbnav":
        version = p["version"]
    bins.update(t["name"] for t in p["targets"] if "bin" in t["kind"])
if version is None:
    sys.exit("no uwbnav package in the workspace")
bins.discard("uwbnav")
print(version, " ".join(sorted(bins)))
' <<<"$meta") || die "cannot read the workspace's binaries from cargo metadata"
# shellcheck disable=SC2206 # names of cargo targets: no spaces
bins=($bins)
[[ " ${bins[*]} " == *" obf-estimator "* ]] || die "the workspace has no obf-estimator binary"

start=$SECONDS
if [ -z "$cross" ]; then
  bindir=${CARGO_TARGET_DIR:-$root/target}/release
  strip=strip objdump=objdump
  echo "== cargo build --release --workspace"
  cargo build --release --workspace || die "cargo build --release --workspace failed"
  echo "== cargo build --release -p ros2-bridge-process --no-default-features --features humble"
  cargo build --release -p ros2-bridge-process --no-default-features --features humble \
    || die "the Humble bridge's build failed"
else
  # a target directory of its own: the cross build never waits for (or blocks) a build of
  # target/release, whose lock also covers the build scripts of a --target build
  export CARGO_TARGET_DIR=$root/target/cross
  bindir=$CARGO_TARGET_DIR/$cross/release
  strip=aarch64-linux-gnu-strip objdump=aarch64-linux-gnu-objdump
  export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_LINKER=aarch64-linux-gnu-gcc
  export CC_aarch64_unknown_linux_gnu=aarch64-linux-gnu-gcc
  export CXX_aarch64_unknown_linux_gnu=aarch64-linux-gnu-g++
  export AR_aarch64_unknown_linux_gnu=aarch64-linux-gnu-ar
  export BINDGEN_EXTRA_CLANG_ARGS_aarch64_unknown_linux_gnu="--sysroot=/usr/aarch64-linux-gnu"
  echo "== cargo build --release --workspace --target $cross (in target/cross)"
  cargo build --release --workspace --target "$cross" || die "the $cross build of the workspace failed"
  echo "== cargo build --release -p ros2-bridge-process --no-default-features --features humble --target $cross"
  cargo build --release -p ros2-bridge-process --no-default-features --features humble --target "$cross" \
    || die "the $cross build of the Humble bridge failed"
fi
echo "== built in $((SECONDS - start)) s"

name=uwbnav_${version}_$arch
out=$root/target/debian
stage=$out/$name
rm -rf "$stage"
mkdir -p "$stage/DEBIAN" "$stage/usr/bin" "$stage/usr/lib/uwbnav" "$stage/usr/lib/systemd/system" \
  "$stage/usr/share/uwbnav/launch/campaigns" "$stage/usr/share/doc/uwbnav/examples"

# binaries, stripped (debug line tables make them ~6x larger)
machine=$([ "$arch" = arm64 ] && echo aarch64 || echo x86-64)
stage_bin() { # FILE DEST
  [ -x "$1" ] || die "no $1: the build did not make it"
  "$strip" -o "$2" "$1" || die "$strip $1 failed"
  chmod 0755 "$2"
  "$objdump" -f "$2" | grep -q "architecture: *${machine/x86-64/i386:x86-64}" \
    || die "$1 is not an $arch binary: $("$objdump" -f "$2" | grep architecture)"
}
stage_bin "$bindir/uwbnav" "$stage/usr/bin/uwbnav"
for b in "${bins[@]}"; do
  stage_bin "$bindir/$b" "$stage/usr/lib/uwbnav/$b"
done

# data: every launch file, the campaigns beside them (they name their base launch file as
# ../NAME.toml), the Foxglove layout
for f in launch/*.toml; do
  [ "$(basename "$f")" = Cargo.toml ] && continue
  install -m 0644 "$f" "$stage/usr/share/uwbnav/launch/"
done
install -m 0644 launch/campaigns/*.toml "$stage/usr/share/uwbnav/launch/campaigns/"
install -m 0644 launch/foxglove-layout.json "$stage/usr/share/uwbnav/"

# the unit, the manual, the examples (nothing in /etc: dpkg -r would keep a conffile)
pkg=launch/package
install -m 0644 "$pkg/uwbnav@.service" "$stage/usr/lib/systemd/system/"
install -m 0644 "$pkg/README.md" "$stage/usr/share/doc/uwbnav/README.md"
install -m 0644 "$pkg/99-uwbnav-serial.rules" "$stage/usr/share/doc/uwbnav/examples/"
install -m 0644 "$pkg/uwbnav.default" "$stage/usr/share/doc/uwbnav/examples/"
cat >"$stage/usr/share/doc/uwbnav/copyright" <<'EOF'
Format: https://www.debian.org/doc/packaging-manuals/copyright-format/1.0/
Upstream-Name: uwbnav

Files: *
Copyright: uwbnav developers
License: Apache-2.0
 On Debian systems, the full text of the Apache License 2.0 is in
 /usr/share/common-licenses/Apache-2.0.
EOF
chmod 0644 "$stage/usr/share/doc/uwbnav/copyright"
for s in postinst prerm postrm; do
  install -m 0755 "$pkg/debian/$s" "$stage/DEBIAN/$s"
done

# Depends: the Debian package of every shared library the binaries need, at least the
# version of the newest symbol version they use
depends=(adduser)
needed=$(for f in "$stage"/usr/bin/* "$stage"/usr/lib/uwbnav/*; do
  "$objdump" -p "$f" | awk '$1 == "NEEDED" {print $2}'
done | sort -u)
glibc="" gcc=""
for lib in $needed; do
  case "$lib" in
    libc.so.6 | libm.so.6 | libpthread.so.0 | libdl.so.2 | librt.so.1 | libutil.so.1 | ld-linux-*.so.*) glibc=yes ;;
    libgcc_s.so.1) gcc=yes ;;
    *) die "a binary needs $lib, whose Debian package build.sh does not know: add it to the Depends table" ;;
  esac
done
symbol_version() { # PREFIX: the newest PREFIX_x.y the binaries use
  for f in "$stage"/usr/bin/* "$stage"/usr/lib/uwbnav/*; do
    "$objdump" -T "$f" | grep -oE "\b$1_[0-9]+(\.[0-9]+)*\b" || true
  done | sed "s/^$1_//" | sort -uV | tail -n1
}
[ -n "$glibc" ] && depends+=("libc6 (>= $(symbol_version GLIBC))")
[ -n "$gcc" ] && depends+=("libgcc-s1 (>= $(symbol_version GCC))")

deps=$(printf '%s, ' "${depends[@]}")
deps=${deps%, }
installed=$(du -sk --apparent-size "$stage/usr" | cut -f1)
cat >"$stage/DEBIAN/control" <<EOF
Package: uwbnav
Version: $version
Architecture: $arch
Maintainer: ${DEBFULLNAME:-uwbnav developers} <${DEBEMAIL:-uwbnav@localhost}>
Installed-Size: $installed
Depends: $deps
Recommends: fonts-dejavu-core
Section: misc
Priority: optional
Description: uncertainty-aware navigation of indoor robots localised by UWB
 uwbnav runs a real-time navigation pipeline on the robot computer: an
 observability-based filter estimates the robot's pose from UWB anchor ranges
 and wheel odometry, and an artificial-potential-field planner steers it to its
 goal along the path that keeps the localisation uncertainty low. Each part is
 its own process; they talk over iceoryx2 shared memory.
 .
 The package holds the uwbnav command, its process binaries, the launch files
 and campaigns, and the systemd unit uwbnav@.service, which runs one pipeline
 per launch file as the system user uwbnav.
EOF
(cd "$stage" && find usr -type f -print0 | sort -z | xargs -0 md5sum >DEBIAN/md5sums)
chmod 0644 "$stage/DEBIAN/control" "$stage/DEBIAN/md5sums"

deb=$out/$name.deb
dpkg-deb --root-owner-group --build "$stage" "$deb" >/dev/null || die "dpkg-deb --build failed"
rm -rf "$stage"
echo "== $deb ($(du -h "$deb" | cut -f1), installed $((installed / 1024)) MiB; Depends: $deps)"
