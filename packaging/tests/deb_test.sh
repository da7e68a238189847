#!/usr/bin/env bash
# The Debian package for real (issue 18): `cpack -G DEB` from the build folder, then
# `apt-get install ./neuropose_<version>_amd64.deb` in a fresh Debian 12 minbase root made by
# debootstrap from the machine's own mirror, so that the package's dependencies (read off the
# binaries by dpkg-shlibdeps) must bring in everything. Checked: what the package holds, the
# system user, the conffile, and the installed daemon started from /etc/neuropose as that
# user: health SERVING and one solve with the installed CLI.
#   deb_test.sh BUILD_DIR
# NEUROPOSE_DEB_ROOT_CACHE=DIR keeps a pristine minbase tarball in DIR (debootstrap takes
# about a minute); the install always starts from the pristine root. Exit 77 (skip) only when
# not root, without debootstrap, or when the mirror cannot be reached.
set -euo pipefail
readonly exit_skip=77
skip() { echo "SKIP: $*"; exit "$exit_skip"; }
fail() { echo "FAIL: $*" >&2; exit 1; }
[ $# -eq 1 ] || { echo "usage: deb_test.sh BUILD_DIR" >&2; exit 2; }
[ "$(id -u)" -eq 0 ] || skip "needs root (debootstrap, chroot)"
command -v debootstrap >/dev/null || skip "debootstrap is not installed (tools/setup.sh installs it)"
build="$(cd "$1" && pwd)"
readonly build suite=bookworm

work="$(mktemp -d)"
daemon_pid=""
cleanup() {
  [ -n "$daemon_pid" ] && kill -KILL "$daemon_pid" 2>/dev/null && wait "$daemon_pid" 2>/dev/null
  for m in "$work/root/dev/null" "$work/root/dev/urandom" "$work/root/proc"; do
    mountpoint -q "$m" 2>/dev/null && umount -l "$m"
  done
  if grep -q " $work/" /proc/self/mountinfo; then
    echo "deb_test: something is still mounted under $work; left in place" >&2
  else
    rm -rf "$work"
  fi
}
trap cleanup EXIT

# 1. The package.
(cd "$work" && cpack -G DEB --config "$build/CPackConfig.cmake" -B "$work/pkg" >"$work/cpack.log" 2>&1) ||
  { cat "$work/cpack.log"; fail "cpack -G DEB failed"; }
deb="$(ls "$work"/pkg/neuropose_*_amd64.deb)"
version="$(dpkg-deb -f "$deb" Version)"
[ "$(basename "$deb")" = "neuropose_${version}_amd64.deb" ] || fail "package named $(basename "$deb")"
dpkg-deb -c "$deb" | awk '{print $6}' >"$work/contents"
for f in ./usr/bin/neuroposed ./usr/bin/neuropose ./usr/lib/systemd/system/neuroposed.service \
    ./etc/neuropose/neuroposed.json ./usr/include/neuropose/client.h \
    ./usr/share/neuropose/models/builtin/model.json ./usr/lib/cmake/neuropose/neuroposeConfig.cmake; do
  grep -qxF "$f" "$work/contents" || fail "the package has no $f"
done
grep -qx /etc/neuropose/neuroposed.json <<<"$(dpkg-deb -I "$deb" conffiles)" || fail "the config is not a conffile"
depends="$(dpkg-deb -f "$deb" Depends)"
for lib in libgrpc++1.51 libprotobuf32 libopencv-core406 libprometheus-cpp-pull1.0; do
  [[ $depends == *"$lib"* ]] || fail "Depends lacks $lib: $depends"
done
echo "ok: $(basename "$deb") ($(du -h "$deb" | cut -f1)), Depends read off the binaries"

# 2. A fresh root.
mirror="$(sed -n 's/^URIs: *//p' /etc/apt/sources.list.d/*.sources 2>/dev/null | head -1)"
[ -n "$mirror" ] || mirror="$(awk '$1 == "deb" { print $2; exit }' /etc/apt/sources.list 2>/dev/null)"
[ -n "$mirror" ] || mirror=http://deb.debian.org/debian
cache="${NEUROPOSE_DEB_ROOT_CACHE:-}"
tarball="${cache:+$cache/minbase-$suite.tar}"
mkdir -p "$work/root"
if [ -n "$tarball" ] && [ -s "$tarball" ]; then
  tar -xf "$tarball" -C "$work/root"
else
  debootstrap --variant=minbase "$suite" "$work/root" "$mirror" >"$work/debootstrap.log" 2>&1 || {
    tail -5 "$work/debootstrap.log"
    grep -qiE "Failed getting release file|Temporary failure|Could not resolve|unable to fetch" \
      "$work/debootstrap.log" && skip "debootstrap could not reach $mirror"
    fail "debootstrap failed"
  }
  if [ -n "$tarball" ]; then mkdir -p "$cache" && tar -cf "$tarball" -C "$work/root" .; fi
fi
[ ! -e "$work/root/usr/lib/x86_64-linux-gnu/libgrpc++.so.1.51" ] || fail "the root is not fresh"
cp /etc/resolv.conf "$work/root/etc/resolv.conf"
touch "$work/root/dev/null" "$work/root/dev/urandom" 2>/dev/null || true
mount --bind /dev/null "$work/root/dev/null"
mount --bind /dev/urandom "$work/root/dev/urandom"
mount -t proc proc "$work/root/proc"
cp "$deb" "$work/root/tmp/"

# 3. apt-get install ./the.deb, timed (target: < 2 minutes with the download).
started=$SECONDS
chroot "$work/root" apt-get update >"$work/apt.log" 2>&1 || { tail "$work/apt.log"; fail "apt-get update"; }
DEBIAN_FRONTEND=noninteractive chroot "$work/root" apt-get install -y --no-install-recommends \
  "/tmp/$(basename "$deb")" >>"$work/apt.log" 2>&1 || { tail -20 "$work/apt.log"; fail "apt-get install"; }
echo "ok: apt-get install ./$(basename "$deb") in a fresh root: $((SECONDS - started)) s"
chroot "$work/root" getent passwd neuropose >/dev/null || fail "no system user neuropose"
[ -f "$work/root/etc/neuropose/neuroposed.json" ] || fail "no /etc/neuropose/neuroposed.json"

# 4. The installed daemon from the installed config, as the package's user, on loopback.
chroot "$work/root" setpriv --reuid=neuropose --regid=neuropose --clear-groups -- \
  /usr/bin/neuroposed --config /etc/neuropose/neuroposed.json --listen 127.0.0.1:0 \
  --metrics-listen off >"$work/daemon.out" 2>"$work/daemon.err" &
daemon_pid=$!
address=""
for _ in $(seq 100); do
  address="$(sed -n 's/^neuroposed: serving on //p' "$work/daemon.out")"
  [ -n "$address" ] && break
  sleep 0.1
done
[ -n "$address" ] || fail "the installed daemon did not start: $(cat "$work/daemon.out" "$work/daemon.err")"
grep -q "models builtin" "$work/daemon.out" || fail "no models from /usr/share/neuropose: $(cat "$work/daemon.out")"
[ "$(chroot "$work/root" /usr/bin/neuropose health --server "$address")" = SERVING ] ||
  fail "health is not SERVING"
/usr/bin/python3 - >"$work/root/tmp/problem.jsonl" <<'PY'
import json, math
K = [[600, 0, 320], [0, 600, 240], [0, 0, 1]]
a, b = 0.4, -0.3  # rotations about y, then x
Ry = [[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]]
Rx = [[1, 0, 0], [0, math.cos(b), -math.sin(b)], [0, math.sin(b), math.cos(b)]]
R = [[sum(Ry[i][k] * Rx[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
t = [0.05, -0.02, 0.8]
points3d = [[x, y, z] for x in (-0.1, 0.1) for y in (-0.1, 0.1) for z in (-0.1, 0.1)]
points3d += [[0, -0.1, -0.1], [0.1, 0, 0.1], [-0.1, 0.1, 0], [0, 0.1, 0.1]]
points2d = []
for X in points3d:
    c = [sum(R[i][j] * X[j] for j in range(3)) + t[i] for i in range(3)]
    points2d.append([600 * c[0] / c[2] + 320, 600 * c[1] / c[2] + 240])
print(json.dumps({"id": "cube", "K": K, "points2d": points2d, "points3d": points3d}))
PY
chroot "$work/root" /usr/bin/neuropose solve --server "$address" --input /tmp/problem.jsonl \
  >"$work/solve.out" || fail "the installed CLI's solve failed: $(cat "$work/solve.out")"
grep -q '"ok":true' "$work/solve.out" || fail "solve: $(cat "$work/solve.out")"
echo "ok: the installed daemon (user neuropose, /etc/neuropose config) is SERVING and solved: $(head -c 160 "$work/solve.out")"
kill -TERM "$daemon_pid"
wait "$daemon_pid" || fail "the installed daemon exited non-zero after SIGTERM"
daemon_pid=""
echo PASS
