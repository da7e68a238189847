#!/usr/bin/env bash
# The registry-free image path: a Debian 12 minbase root file system made by debootstrap from
# the machine's own apt mirror, with only runtime-packages.txt (and what those depend on), the
# daemon, its config and a non-root user; packed with umoci into an OCI image layout and an
# OCI archive that `podman load` and `skopeo copy oci-archive:` import.
#   build-rootfs.sh OUT_DIR NEUROPOSED_BINARY [CONFIG]
#   build-rootfs.sh --glx-stub FILE.deb      (only writes the GL stub package; see below)
# CONFIG defaults to deploy/systemd/neuroposed.json (0.0.0.0:50051, metrics on 0.0.0.0:9464).
# Produces:
#   OUT_DIR/rootfs/            the base root file system, kept as a cache: OUT_DIR/rootfs.stamp
#                              records the package list and mirrors it was made from, and a
#                              different list or mirror rebuilds it
#   OUT_DIR/oci/               OCI image layout, tag "neuroposed"
#   OUT_DIR/neuroposed-oci.tar the same as an OCI archive
# Environment: NEUROPOSE_ROOTFS_CACHE, a directory to keep rootfs/ and rootfs.stamp in instead
# of OUT_DIR; NEUROPOSE_MIRROR and NEUROPOSE_SECURITY_MIRROR override the mirrors read from
# /etc/apt; NEUROPOSE_IMAGE_UID (10001) is the image's user and group id.
# Needs root, debootstrap and umoci (tools/setup.sh installs both). Exit 1 on any failure;
# exit 4 when debootstrap cannot reach the mirror (image_test.sh skips on that).
set -euo pipefail

# The GL stub. OpenCV's core library links libGLX.so.0 (libglx0), and libglx0 depends on
# libglx-mesa0, which pulls Mesa's drivers and LLVM: about 170 MiB that the daemon never uses,
# since it never creates a GL context (libGLX only loads a vendor library when one is made).
# This empty package provides libglx-mesa0; installed before the runtime packages, it keeps
# apt from installing the real one. The Containerfile's runtime stage uses it too.
readonly stub_version=1.0
make_glx_stub() {  # make_glx_stub FILE.deb
  local dir
  dir="$(mktemp -d)"
  mkdir -p "$dir/DEBIAN"
  cat >"$dir/DEBIAN/control" <<CONTROL
Package: neuropose-glx-stub
Version: $stub_version
Architecture: all
Maintainer: neuropose <neuropose@localhost>
Provides: libglx-mesa0
Section: misc
Priority: optional
Description: stands in for libglx-mesa0 in the neuroposed image
 neuroposed loads libGLX.so.0 because OpenCV links it, but never creates a GL
 context, so no GL vendor library (Mesa, LLVM) is needed in the image.
CONTROL
  dpkg-deb --root-owner-group --build "$dir" "$1" >/dev/null
  rm -rf "$dir"
}
if [ "${1:-}" = "--glx-stub" ]; then
  [ $# -eq 2 ] || { echo "usage: build-rootfs.sh --glx-stub FILE.deb" >&2; exit 1; }
  make_glx_stub "$2"
  exit 0
fi

[ $# -ge 2 ] && [ $# -le 3 ] || {
  echo "usage: build-rootfs.sh OUT_DIR NEUROPOSED_BINARY [CONFIG]" >&2
  exit 1
}
here="$(cd "$(dirname "$0")" && pwd)"
readonly here
mkdir -p "$1"
out="$(cd "$1" && pwd)"
binary="$(readlink -f "$2")"
config="$(readlink -f "${3:-$here/../systemd/neuroposed.json}")"
readonly out binary config
mkdir -p "${NEUROPOSE_ROOTFS_CACHE:-$out}"
cache="$(cd "${NEUROPOSE_ROOTFS_CACHE:-$out}" && pwd)"
readonly cache
readonly suite=bookworm tag=neuroposed uid="${NEUROPOSE_IMAGE_UID:-10001}"
readonly exit_unreachable=4

say() { echo "build-rootfs: $*" >&2; }
die() {
  say "$*"
  exit 1
}

[ "$(id -u)" -eq 0 ] || die "needs root (debootstrap, chroot, file ownership in the image)"
for tool in debootstrap umoci chroot unshare useradd groupadd; do
  command -v "$tool" >/dev/null || die "$tool is not installed (tools/setup.sh installs it)"
done
[ -x "$binary" ] || die "$2 is not an executable"
[ -f "$config" ] || die "${3:-the default config} does not exist"

# The package list: runtime-packages.txt without comments and blank lines, comma-joined.
packages="$(sed 's/#.*//' "$here/runtime-packages.txt" | tr -d ' \t' | grep . | paste -sd, -)"
readonly packages
[ -n "$packages" ] || die "runtime-packages.txt lists no package"

# apt_uri SUITE: the first URI the machine's apt sources (deb822 .sources files and one-line
# .list files) use for SUITE, or nothing.
apt_uri() {
  local suite_wanted="$1" file
  for file in /etc/apt/sources.list.d/*.sources; do
    [ -f "$file" ] || continue
    awk -v want="$suite_wanted" '
      function flush() {
        if (types ~ /(^| )deb( |$)/ && enabled != "no" && (" " suites " ") ~ (" " want " ") && uris != "") {
          split(uris, u, " "); print u[1]; found = 1; exit
        }
        types = ""; suites = ""; uris = ""; enabled = ""
      }
      /^[ \t]*#/ { next }
      /^[ \t]*$/ { flush(); next }
      { key = tolower($1); sub(/^[^:]*:[ \t]*/, ""); value = $0 }
      key == "types:" { types = value } key == "suites:" { suites = value }
      key == "uris:" { uris = value } key == "enabled:" { enabled = tolower(value) }
      END { if (!found) flush() }' "$file"
  done
  for file in /etc/apt/sources.list /etc/apt/sources.list.d/*.list; do
    [ -f "$file" ] || continue
    sed -e 's/#.*//' -e 's/\[[^]]*\]//' "$file" | awk -v want="$suite_wanted" '$1 == "deb" && $3 == want { print $2 }'
  done
}
mirror="${NEUROPOSE_MIRROR:-$(apt_uri "$suite" | sed -n 1p)}"
security="${NEUROPOSE_SECURITY_MIRROR:-$(apt_uri "$suite-security" | sed -n 1p)}"
readonly mirror security
[ -n "$mirror" ] || die "no apt source for '$suite' in /etc/apt (set NEUROPOSE_MIRROR)"

# Refuses to delete a directory that still has something mounted under it.
safe_rm() {
  local dir
  for dir in "$@"; do
    [ -e "$dir" ] || continue
    if awk -v d="$(readlink -f "$dir")" '$5 == d || index($5, d "/") == 1 { found = 1 } END { exit !found }' \
      /proc/self/mountinfo; then
      die "something is still mounted under $dir; not deleting it"
    fi
    rm -rf "$dir"
  done
}

# The base: a minbase debootstrap; then, with apt inside it, the suite's updates and security
# fixes and the runtime packages (apt resolves them exactly as the Containerfile's runtime
# stage does, GL stub included). Cached by stamp.
stamp_text="$(printf 'format=2\nsuite=%s\nmirror=%s\nsecurity=%s\npackages=%s\nstub=%s\n' \
  "$suite" "$mirror" "$security" "$packages" "$stub_version")"
rootfs="$cache/rootfs"
if [ -d "$rootfs" ] && [ -f "$cache/rootfs.stamp" ] && [ "$(cat "$cache/rootfs.stamp")" = "$stamp_text" ]; then
  say "reusing $rootfs (same packages and mirrors as $cache/rootfs.stamp)"
else
  safe_rm "$rootfs" "$cache/rootfs.stamp" "$cache/rootfs.tmp"
  say "debootstrap --variant=minbase $suite from $mirror"
  started=$SECONDS
  if ! debootstrap --variant=minbase "$suite" "$cache/rootfs.tmp" "$mirror" \
    >"$cache/debootstrap.log" 2>&1; then
    tail -20 "$cache/debootstrap.log" >&2
    # Release file not fetched, or no route to the mirror: the mirror is not reachable.
    if grep -qE "Failed getting release file|Couldn't download|Could not resolve|Failed to connect|Connection refused|Temporary failure|unable to fetch" \
      "$cache/debootstrap.log"; then
      say "debootstrap could not reach $mirror"
      exit "$exit_unreachable"
    fi
    die "debootstrap failed; $cache/debootstrap.log has the whole log"
  fi
  say "debootstrap took $((SECONDS - started)) s"
  {
    printf 'Types: deb\nURIs: %s\nSuites: %s %s-updates\nComponents: main\nSigned-By: /usr/share/keyrings/debian-archive-keyring.gpg\n' \
      "$mirror" "$suite" "$suite"
    [ -z "$security" ] ||
      printf '\nTypes: deb\nURIs: %s\nSuites: %s-security\nComponents: main\nSigned-By: /usr/share/keyrings/debian-archive-keyring.gpg\n' \
        "$security" "$suite"
  } >"$cache/rootfs.tmp/etc/apt/sources.list.d/debian.sources"
  rm -f "$cache/rootfs.tmp/etc/apt/sources.list"
  make_glx_stub "$cache/rootfs.tmp/tmp/glx-stub.deb"
  IFS=, read -r -a package_array <<<"$packages"
  started=$SECONDS
  # A private mount namespace, so proc (for the maintainer scripts) goes away with it.
  if ! unshare --mount --fork -- sh -euc '
      mount --make-rprivate /
      mount -t proc proc "$1/proc"
      root="$1"
      shift
      chroot "$root" dpkg -i /tmp/glx-stub.deb
      chroot "$root" env DEBIAN_FRONTEND=noninteractive apt-get -q update
      chroot "$root" env DEBIAN_FRONTEND=noninteractive apt-get -q -y \
        -o Dpkg::Options::=--force-confold upgrade
      chroot "$root" env DEBIAN_FRONTEND=noninteractive apt-get -q -y --no-install-recommends \
        -o Dpkg::Options::=--force-confold install "$@"
      chroot "$root" apt-get clean
      rm -f "$root/tmp/glx-stub.deb"' sh "$cache/rootfs.tmp" "${package_array[@]}" \
    >>"$cache/debootstrap.log" 2>&1; then
    tail -20 "$cache/debootstrap.log" >&2
    die "installing the runtime packages failed; $cache/debootstrap.log has the whole log"
  fi
  say "apt-get upgrade and install of the runtime packages took $((SECONDS - started)) s"
  if grep -qx 'install ok installed' <<<"$(chroot "$cache/rootfs.tmp" dpkg-query -W -f='${Status}' libglx-mesa0 2>/dev/null)"; then
    die "libglx-mesa0 was installed despite the stub"
  fi
  mv "$cache/rootfs.tmp" "$rootfs"
  printf '%s\n' "$stamp_text" >"$cache/rootfs.stamp"
fi

# The image: a fresh umoci layout, its empty bundle filled with a copy of the base plus the
# daemon, the config and the user; the cached base is left as debootstrap made it.
safe_rm "$out/oci" "$out/bundle" "$out/neuroposed-oci.tar"
umoci init --layout "$out/oci"
umoci new --image "$out/oci:$tag"
umoci unpack --image "$out/oci:$tag" "$out/bundle" >/dev/null
image_root="$out/bundle/rootfs"
cp -a "$rootfs/." "$image_root/"
install -D -m 0755 "$binary" "$image_root/usr/bin/neuroposed"
install -D -m 0644 "$config" "$image_root/etc/neuropose/neuroposed.json"
# The SPose models the config serves for event input (models_dir).
for model in "$here/../../models"/*/; do
  [ -f "$model/model.json" ] || continue
  name="$(basename "$model")"
  install -D -m 0644 -t "$image_root/usr/share/neuropose/models/$name" \
    "$model/model.json" "$model/weights.bin"
done
groupadd --root "$image_root" --gid "$uid" neuropose
useradd --root "$image_root" --uid "$uid" --gid "$uid" --no-create-home \
  --home-dir /nonexistent --shell /usr/sbin/nologin neuropose
# What a container needs not carry: device nodes (the runtime makes /dev), the build host's
# identity and resolver, package caches and indexes, logs, documentation (copyright kept).
find "$image_root/dev" -mindepth 1 -delete
rm -f "$image_root/etc/hostname" "$image_root/etc/resolv.conf" "$image_root/etc/machine-id"
rm -rf "$image_root/var/lib/apt/lists/"* "$image_root/var/cache/apt/"* \
  "$image_root/var/cache/debconf/"*-old "$image_root/var/cache/ldconfig/aux-cache" \
  "$image_root/usr/share/man/"* "$image_root/usr/share/info/"* "$image_root/usr/share/lintian/"*
find "$image_root/var/log" -type f -delete
find "$image_root/usr/share/doc" -mindepth 1 ! -type d ! -name copyright -delete
find "$image_root/usr/share/doc" -mindepth 1 -type d -empty -delete
rm -rf "$image_root/tmp/"* "$image_root/var/tmp/"*

umoci repack --image "$out/oci:$tag" --history.created_by "deploy/image/build-rootfs.sh" \
  "$out/bundle"
umoci config --image "$out/oci:$tag" --history.created_by "deploy/image/build-rootfs.sh" \
  --os linux --architecture "$(dpkg --print-architecture)" \
  --config.user "$uid:$uid" --config.workingdir / \
  --config.env PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
  --config.entrypoint /usr/bin/neuroposed --config.entrypoint --config \
  --config.entrypoint /etc/neuropose/neuroposed.json \
  --config.exposedports 50051/tcp --config.exposedports 9464/tcp \
  --config.stopsignal SIGTERM \
  --config.label org.opencontainers.image.title=neuroposed \
  --config.label "org.opencontainers.image.description=NeuroPnP pose service (gRPC); Debian $suite minbase by debootstrap"
umoci gc --layout "$out/oci"
unpacked_mib="$(($(du -sb "$image_root" | cut -f1) / 1024 / 1024))"
safe_rm "$out/bundle"
tar -C "$out/oci" --numeric-owner -cf "$out/neuroposed-oci.tar" oci-layout index.json blobs

archive_mib="$(($(stat -c %s "$out/neuroposed-oci.tar") / 1024 / 1024))"
say "image $out/oci:$tag and $out/neuroposed-oci.tar"
echo "image size: ${unpacked_mib} MiB unpacked, ${archive_mib} MiB as the OCI archive (gzip layer)"
