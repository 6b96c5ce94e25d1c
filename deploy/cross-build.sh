#!/usr/bin/env bash
# Cross-builds nav-node for small aarch64 flight CPUs (aarch64-unknown-linux-gnu) on an x86-64
# Debian/Ubuntu host, installing what it needs (the rustup target; Debian's gcc-aarch64-linux-gnu,
# libc6-dev-arm64-cross and qemu-user), then smoke-tests the result under qemu-aarch64: the
# golden-vector test (tract on aarch64 reproduces the committed vectors) and
# `nav-node bench --frames 20`. Emulated timings mean nothing: measure on the target.
#
#   deploy/cross-build.sh            # then: DESTDIR=/mnt/rootfs deploy/install.sh aarch64-unknown-linux-gnu
set -euo pipefail
cd "$(dirname "$0")/.."
T=aarch64-unknown-linux-gnu
SYSROOT=/usr/aarch64-linux-gnu

rustup target list --installed | grep -qx "$T" || rustup target add "$T"
need=()
command -v aarch64-linux-gnu-gcc >/dev/null || need+=(gcc-aarch64-linux-gnu)
[ -f "$SYSROOT/include/stdio.h" ] || need+=(libc6-dev-arm64-cross)
command -v qemu-aarch64 >/dev/null || need+=(qemu-user)
if [ ${#need[@]} -gt 0 ]; then
  echo "cross-build: installing ${need[*]}"
  sudo=""; [ "$(id -u)" -eq 0 ] || sudo=sudo
  $sudo apt-get install -y -q "${need[@]}" || { $sudo apt-get update -q && $sudo apt-get install -y -q "${need[@]}"; }
fi

export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_LINKER=aarch64-linux-gnu-gcc
export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_RUNNER="qemu-aarch64 -L $SYSROOT"
export CC_aarch64_unknown_linux_gnu=aarch64-linux-gnu-gcc
export CXX_aarch64_unknown_linux_gnu=aarch64-linux-gnu-g++
export AR_aarch64_unknown_linux_gnu=aarch64-linux-gnu-ar
# iceoryx2's POSIX layer runs bindgen over the target's libc headers
export BINDGEN_EXTRA_CLANG_ARGS_aarch64_unknown_linux_gnu="--sysroot=$SYSROOT -I$SYSROOT/include"

cargo build --release --target "$T" -p nav-node
file "target/$T/release/nav-node" 2>/dev/null || true
echo "cross-build: smoke tests under qemu-aarch64 (emulated timings mean nothing)"
cargo test --release --target "$T" -p nav-pipeline --test golden
qemu-aarch64 -L "$SYSROOT" "target/$T/release/nav-node" bench --frames 20 --period-ms 1000000 \
  --config deploy/config/nav-node.toml
echo "cross-build: target/$T/release/nav-node ok"
