#!/usr/bin/env bash
# Installs nav-node: binary, flight model, flight profile, iceoryx2 configuration, service unit,
# C header. On the target itself, or into an image with DESTDIR:
#
#   deploy/install.sh                                          # this machine (root), host build
#   DESTDIR=/mnt/rootfs deploy/install.sh aarch64-unknown-linux-gnu   # after deploy/cross-build.sh
#
# Existing files in /etc/nav are kept (the new ones are written next to them as *.new).
set -euo pipefail
cd "$(dirname "$0")/.."
target=${1:-}
bin=target/${target:+$target/}release/nav-node
if [ ! -x "$bin" ]; then
  echo "install: $bin is not built: cargo build --release -p nav-node${target:+ --target $target} (or deploy/cross-build.sh)" >&2
  exit 1
fi
D=${DESTDIR:-}
etc() { # source, destination under /etc/nav: keep what the operator configured
  local dst="$D/etc/nav/$2"
  if [ -e "$dst" ] && ! cmp -s "$1" "$dst"; then
    install -Dm644 "$1" "$dst.new"
    echo "install: kept $dst; the new version is $dst.new"
  else
    install -Dm644 "$1" "$dst"
  fi
}
install -Dm755 "$bin" "$D/usr/local/bin/nav-node"
for f in models/flight/*; do
  install -Dm644 "$f" "$D/usr/share/nav-node/models/flight/$(basename "$f")"
done
etc deploy/config/nav-node-flight.toml nav-node.toml
etc deploy/iceoryx2/iceoryx2.toml iceoryx2.toml
install -Dm644 deploy/systemd/nav-node.service "$D/etc/systemd/system/nav-node.service"
install -Dm644 deploy/README.md "$D/usr/share/doc/nav-node/README.md"
install -Dm644 nav-node/msgs/include/nav_msgs.h "$D/usr/local/include/nav_msgs.h"
if [ -z "$D" ]; then
  id nav >/dev/null 2>&1 || useradd --system --no-create-home --shell /usr/sbin/nologin nav
  command -v systemctl >/dev/null && systemctl daemon-reload || true
  echo "install: done; check it with: nav-node check --config /etc/nav/nav-node.toml"
  echo "         then: systemctl enable --now nav-node"
else
  echo "install: done into $D; on the target: useradd --system nav; systemctl enable nav-node"
fi
