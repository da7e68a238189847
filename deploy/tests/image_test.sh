#!/usr/bin/env bash
# The registry-free image for real: deploy/image/build-rootfs.sh builds the root file system
# and the OCI image under ${NEUROPOSE_BUILD_DIR:-<repo>/build}/image, then the image is
# started without a container engine: `umoci unpack` makes a runtime bundle, and the bundle's
# entrypoint runs as PID 1 of a new PID and mount namespace, chrooted into the read-only
# rootfs, as the image's non-root user with no capabilities (the host's network namespace, so
# loopback reaches it). Checked: what the image holds (no toolchain, no GL drivers, no device
# nodes, every library of the daemon resolved by ldd inside it), health, streams on three
# backends, /metrics, and SIGTERM ending in exit 0.
#   image_test.sh NEUROPOSED NEUROPOSE
# NEUROPOSE_IMAGE_CACHE=DIR keeps the base root file system in DIR and reuses it while the
# package list and mirrors are the same (debootstrap takes about a minute); without it the
# base is made anew. Exit 77 (skip) only when not root or when the mirror cannot be reached.
set -euo pipefail
readonly exit_skip=77
skip() {
  echo "SKIP: $*"
  exit "$exit_skip"
}
[ $# -eq 2 ] || { echo "usage: image_test.sh NEUROPOSED NEUROPOSE" >&2; exit 2; }
[ "$(id -u)" -eq 0 ] || skip "needs root (debootstrap, chroot and namespaces)"
daemon_bin="$(readlink -f "$1")"
client_bin="$(readlink -f "$2")"
readonly daemon_bin client_bin
readonly image_dir="${NEUROPOSE_BUILD_DIR:-$(cd "$(dirname "$0")/../.." && pwd)/build}/image"
build_rootfs="$(cd "$(dirname "$0")/../image" && pwd)/build-rootfs.sh"
readonly build_rootfs
test_started=$SECONDS

work="$(mktemp -d)"
runner_pid=""
cleanup() {
  # The daemon is PID 1 of its namespace: killing it ends the namespace, its mounts with it.
  if [ -n "$runner_pid" ] && kill -0 "$runner_pid" 2>/dev/null; then
    local child
    for child in $(cat "/proc/$runner_pid/task/$runner_pid/children" 2>/dev/null); do
      kill -KILL "$child" 2>/dev/null || true
    done
    kill -KILL "$runner_pid" 2>/dev/null || true
    wait "$runner_pid" 2>/dev/null || true
  fi
  if [ -z "${KEEP:-}" ]; then
    if grep -q " $work/" /proc/self/mountinfo; then
      echo "image_test: something is still mounted under $work; left in place" >&2
    else
      rm -rf "$work"
    fi
  fi
}
trap cleanup EXIT
fail() {
  echo "FAIL: $*" >&2
  exit 1
}
passed=0
ok() {
  echo "ok: $*"
  passed=$((passed + 1))
}
for tool in debootstrap umoci unshare chroot curl; do
  command -v "$tool" >/dev/null || fail "$tool is not installed (tools/setup.sh installs it)"
done

# 1. Build, timed. Without a cache directory the base is made from scratch.
if [ -n "${NEUROPOSE_IMAGE_CACHE:-}" ]; then
  export NEUROPOSE_ROOTFS_CACHE="$NEUROPOSE_IMAGE_CACHE"
else
  unset NEUROPOSE_ROOTFS_CACHE
  rm -rf "$image_dir/rootfs" "$image_dir/rootfs.stamp" "$image_dir/rootfs.tmp"
fi
started=$SECONDS
rc=0
"$build_rootfs" "$image_dir" "$daemon_bin" >"$work/build.out" 2>"$work/build.err" || rc=$?
cat "$work/build.err" "$work/build.out"
[ "$rc" -ne 4 ] || skip "debootstrap could not reach the mirror (see above)"
[ "$rc" -eq 0 ] || fail "build-rootfs.sh exited $rc"
echo "image_test: image built in $((SECONDS - started)) s"
for artifact in oci/index.json neuroposed-oci.tar; do
  [ -s "$image_dir/$artifact" ] || fail "build-rootfs.sh made no $artifact"
done
# grep reads the whole listing: with pipefail, `grep -q` quitting early would SIGPIPE tar.
tar -tf "$image_dir/neuroposed-oci.tar" | grep -x 'index.json' >/dev/null ||
  fail "neuroposed-oci.tar has no index.json at its top"

# 2. A runtime bundle from the OCI image, and what its config says.
umoci unpack --image "$image_dir/oci:neuroposed" "$work/bundle" >/dev/null
readonly root="$work/bundle/rootfs" spec="$work/bundle/config.json"
uid="$(sed -n '/"user": {/,/}/s/.*"uid": \([0-9]*\).*/\1/p' "$spec")"
gid="$(sed -n '/"user": {/,/}/s/.*"gid": \([0-9]*\).*/\1/p' "$spec")"
mapfile -t entrypoint < <(sed -n '/"args": \[/,/\]/s/^[[:space:]]*"\(.*\)",\{0,1\}$/\1/p' "$spec")
[ -n "$uid" ] && [ "$uid" -ne 0 ] && [ -n "$gid" ] && [ "$gid" -ne 0 ] ||
  fail "the image's user is '$uid:$gid', not a non-root numeric user"
[ "${entrypoint[*]}" = "/usr/bin/neuroposed --config /etc/neuropose/neuroposed.json" ] ||
  fail "the image's entrypoint is '${entrypoint[*]}'"
image_config="$(grep -l --binary-files=without-match '"ExposedPorts"' "$image_dir"/oci/blobs/sha256/* | head -1 || true)"
[ -n "$image_config" ] && grep -q '"50051/tcp"' "$image_config" && grep -q '"9464/tcp"' "$image_config" ||
  fail "the image config does not expose 50051/tcp and 9464/tcp"
ok "image user $uid:$gid, entrypoint ${entrypoint[*]}, ports 50051 and 9464"

# 3. What the image holds.
for tool in /usr/bin/gcc /usr/bin/g++ /usr/bin/cc /usr/bin/c++ /usr/bin/ld /usr/bin/as \
  /usr/bin/make /usr/bin/cmake /usr/bin/ninja /usr/bin/clang /usr/include/c++; do
  [ ! -e "$root$tool" ] && [ ! -L "$root$tool" ] || fail "the image has a toolchain: $tool"
done
compgen -G "$root/usr/lib/*/libLLVM*" >/dev/null && fail "the image has LLVM (the GL stub did not work)"
compgen -G "$root/usr/lib/*/dri" >/dev/null && fail "the image has Mesa's drivers"
[ -z "$(find "$root" -xdev \( -type b -o -type c \) -print -quit)" ] ||
  fail "the image has device nodes"
[ -x "$root/usr/bin/neuroposed" ] || fail "the image has no /usr/bin/neuroposed"
cmp -s "$root/usr/bin/neuroposed" "$daemon_bin" || fail "the image's daemon is not $daemon_bin"
grep -q '"listen": "0.0.0.0:50051"' "$root/etc/neuropose/neuroposed.json" ||
  fail "the image's config does not listen on 0.0.0.0:50051"
ok "no compiler, linker, cmake, Mesa or LLVM, no device nodes; the daemon and config in place"

# in_image OUT ERR CMD...: runs CMD in the image in the background (pid in runner_pid): new
# mount and PID namespaces, proc and a minimal /dev, the rootfs bind-mounted read-only,
# chroot, then the image's own setpriv drops to the image user with no capabilities and no
# new privileges. CMD is PID 1 of the namespace; the host's network namespace is shared.
in_image() {
  local out="$1" err="$2"
  shift 2
  unshare --mount --pid --fork --kill-child -- sh -euc '
    root="$1" uid="$2" gid="$3"
    shift 3
    mount --make-rprivate /
    mount --bind "$root" "$root"
    mount -t proc -o nosuid,nodev,noexec proc "$root/proc"
    mount -t tmpfs -o nosuid,noexec,mode=755,size=1m tmpfs "$root/dev"
    for node in null zero full random urandom; do
      touch "$root/dev/$node"
      mount --bind "/dev/$node" "$root/dev/$node"
    done
    mount -o remount,bind,ro "$root"
    exec chroot "$root" /usr/bin/setpriv --reuid="$uid" --regid="$gid" --clear-groups \
      --inh-caps=-all --bounding-set=-all --no-new-privs -- "$@"' \
    sh "$root" "$uid" "$gid" "$@" </dev/null >"$out" 2>"$err" &
  runner_pid=$!
}
# finish: waits for the runner started by in_image; its exit status is the command's.
finish() {
  local rc=0
  wait "$runner_pid" || rc=$?
  runner_pid=""
  return "$rc"
}

# 4. ldd inside the image resolves every library the daemon needs.
in_image "$work/ldd.out" "$work/ldd.err" /usr/bin/ldd /usr/bin/neuroposed
finish || fail "ldd in the image failed: $(cat "$work/ldd.err" "$work/ldd.out")"
if grep -q 'not found' "$work/ldd.out"; then
  fail "libraries missing in the image: $(grep 'not found' "$work/ldd.out" | tr -s ' \t' ' ')"
fi
needed="$(readelf -d "$root/usr/bin/neuroposed" 2>/dev/null | grep -c NEEDED || true)"
ok "ldd in the image resolves all $(grep -c '=>' "$work/ldd.out") libraries" \
  "(${needed:-?} needed directly)"

# 5. The daemon from the image: its entrypoint, with free loopback ports for the test.
in_image "$work/daemon.out" "$work/daemon.err" "${entrypoint[@]}" \
  --listen 127.0.0.1:0 --metrics-listen 127.0.0.1:0
for _ in $(seq 150); do
  grep -q '^neuroposed: metrics on' "$work/daemon.out" && break
  kill -0 "$runner_pid" 2>/dev/null || break
  sleep 0.1
done
address="$(sed -n 's/^neuroposed: serving on //p' "$work/daemon.out")"
metrics="$(sed -n 's/^neuroposed: metrics on //p' "$work/daemon.out")"
[ -n "$address" ] && [ -n "$metrics" ] ||
  fail "the daemon in the image did not start: $(cat "$work/daemon.out" "$work/daemon.err")"
grep -q '^neuroposed: models .*builtin' "$work/daemon.out" ||
  fail "the daemon in the image serves no builtin model: $(grep models "$work/daemon.out")"
daemon_pid=""
read -r daemon_pid _ <"/proc/$runner_pid/task/$runner_pid/children" || true
[ -n "$daemon_pid" ] || fail "no daemon process under the runner"
status="$(cat "/proc/$daemon_pid/status")"
# Here-strings, not `echo | grep -q`: under pipefail, grep -q leaving early fails such a pipeline
# now and then (SIGPIPE in echo; 1 in 2000 here), which failed this test once on a loaded run.
grep -Eq "^Uid:[[:space:]]+${uid}[[:space:]]+${uid}[[:space:]]+${uid}[[:space:]]+${uid}$" <<<"$status" ||
  fail "the daemon does not run as uid $uid: $(echo "$status" | grep ^Uid)"
grep -Eq '^CapEff:[[:space:]]+0+$' <<<"$status" && grep -Eq '^CapBnd:[[:space:]]+0+$' <<<"$status" ||
  fail "the daemon has capabilities: $(echo "$status" | grep ^Cap | tr '\n' ' ')"
grep -Eq '^NoNewPrivs:[[:space:]]+1$' <<<"$status" || fail "the daemon may gain privileges"
grep -Eq '^NSpid:[[:space:]]+[0-9]+[[:space:]]+1$' <<<"$status" ||
  fail "the daemon is not PID 1 of its namespace: $(echo "$status" | grep ^NSpid)"
[ "$(readlink "/proc/$daemon_pid/root")" = "$root" ] || fail "the daemon is not chrooted into $root"
ok "the daemon from the image serves on $address as uid $uid, PID 1, no capabilities"

health="$("$client_bin" health --server "$address" 2>&1)" || fail "health: $health"
[ "$health" = "SERVING" ] || fail "health said '$health'"
ok "health SERVING"
for backend in cpu opencv-epnp loihi2; do
  "$client_bin" stream --server "$address" --demo-frames 3 --backend "$backend" \
    >"$work/stream-$backend.jsonl" 2>"$work/stream-$backend.err" ||
    fail "stream on $backend: $(cat "$work/stream-$backend.err")"
  lines="$(wc -l <"$work/stream-$backend.jsonl")"
  with_pose="$(grep -c '"R":' "$work/stream-$backend.jsonl" || true)"
  [ "$lines" -eq 3 ] && [ "$with_pose" -eq 3 ] &&
    grep -q '3 answered, 3 ok, 0 without a pose, 0 failed' "$work/stream-$backend.err" ||
    fail "stream on $backend: $lines lines, $with_pose poses; $(cat "$work/stream-$backend.err")"
  ok "stream on $backend: $(tail -1 "$work/stream-$backend.err")"
done
curl -sf "http://$metrics/metrics" >"$work/metrics.txt" || fail "no /metrics on $metrics"
grep -q '^neuropose_requests_total{.*backend="cpu".*code="OK".*} 3$' "$work/metrics.txt" ||
  fail "/metrics does not count the 3 cpu frames: $(grep '^neuropose_requests_total' "$work/metrics.txt")"
ok "/metrics counts the frames"

kill -TERM "$daemon_pid"
rc=0
finish || rc=$?
[ "$rc" -eq 0 ] || fail "the daemon exited $rc after SIGTERM: $(cat "$work/daemon.err")"
grep -q 'stopped' "$work/daemon.err" || fail "no 'stopped' line: $(cat "$work/daemon.err")"
ok "SIGTERM: exit 0 ($(tail -1 "$work/daemon.err"))"

echo "image_test: $(sed -n 's/^image size: //p' "$work/build.out")"
echo "image_test: done in $((SECONDS - test_started)) s"
echo "image_test: $passed passed, 0 failed"
