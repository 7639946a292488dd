#!/usr/bin/env bash
# Shows that the Debian package installs on a clean Debian 12 and runs: debootstraps a minimal
# bookworm root (once; reused when given or present), copies it to a scratch root, installs the
# package there with `apt install ./piezo-fms_*.deb`, then runs `piezo-sim --version` and
# `piezo-sim run` on a shipped config. Needs root (chroot, mount) and network access to the
# Debian mirror. Not part of scripts/test.sh (it takes minutes).
# Usage: scripts/test-deb.sh [package.deb] [pristine-root-dir]
set -euo pipefail
cd "$(dirname "$0")/.."
deb=${1:-}
base=${2:-build-deb/bookworm}
mirror=${DEBIAN_MIRROR:-http://deb.debian.org/debian}
[ "$(id -u)" -eq 0 ] || { echo "test-deb: needs root (debootstrap, chroot)" >&2; exit 1; }
if [ -z "$deb" ]; then
  [ -d build ] || scripts/build.sh
  (cd build && cpack -G DEB >/dev/null)
  deb=$(ls build/piezo-fms_*.deb | head -1)
fi
[ -f "$deb" ] || { echo "test-deb: $deb: no such package" >&2; exit 1; }
command -v debootstrap >/dev/null || apt-get install -y -qq debootstrap >/dev/null
if [ ! -f "$base/etc/debian_version" ]; then
  echo "test-deb: debootstrap bookworm into $base"
  mkdir -p "$base"
  debootstrap --variant=minbase bookworm "$base" "$mirror" >/dev/null
fi
root=$(mktemp -d "${TMPDIR:-/tmp}/piezo-deb-root.XXXXXX")
cleanup() { umount "$root/proc" 2>/dev/null || true; rm -rf "$root"; }
trap cleanup EXIT
cp -a "$base/." "$root/"
mount -t proc proc "$root/proc"
cp /etc/resolv.conf "$root/etc/resolv.conf" 2>/dev/null || true
cp "$deb" "$root/tmp/"
name=$(basename "$deb")
echo "test-deb: Debian $(cat "$root/etc/debian_version"), installing $name"
chroot "$root" /usr/bin/env DEBIAN_FRONTEND=noninteractive sh -c \
  "apt-get update -qq && cd /tmp && apt-get install -y -qq --no-install-recommends ./$name >/dev/null"
echo "test-deb: Depends: $(chroot "$root" dpkg-query -W -f='${Depends}' piezo-fms)"
echo "test-deb: \$ piezo-sim --version"
chroot "$root" piezo-sim --version
echo "test-deb: \$ piezo-sim run /usr/share/piezo-fms/configs/default.json --out /tmp/out"
chroot "$root" piezo-sim run /usr/share/piezo-fms/configs/default.json --out /tmp/out
chroot "$root" sh -c 'test -s /tmp/out/trace.csv && test -s /tmp/out/manifest.json'
echo "test-deb: ok"
