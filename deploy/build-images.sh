#!/usr/bin/env bash
# Build every hrc image on this machine with no registry: the binaries are compiled here, statically
# linked (glibc, crt-static), and copied into images FROM scratch (deploy/docker/*.Dockerfile with
# BASE=scratch). Nothing is pulled.
#
#   deploy/build-images.sh            # hrc:local, hrc-perception:local, ... hrc-arm-driver:local, hrc-ros2:local
#   TAG=v1 BASE=debian:bookworm-slim deploy/build-images.sh   # another tag or base (needs the base)
#
# Prints one line per image with its size, and the time the build took.
set -euo pipefail
cd "$(dirname "$0")/.."

tag=${TAG:-local}
base=${BASE:-scratch}
host=$(rustc -vV | sed -n 's/^host: //p')
target_dir=${CARGO_TARGET_DIR:-target}
started=$(date +%s.%N)

# --target is required with crt-static: without it the flag would reach proc-macros, which cannot be
# static. The images need no debug info; the symbols are stripped.
RUSTFLAGS="-C target-feature=+crt-static" \
CARGO_PROFILE_RELEASE_DEBUG=false CARGO_PROFILE_RELEASE_STRIP=symbols \
  cargo build --release --locked --target "$host" --workspace --bins
compiled=$(date +%s.%N)

bins="$target_dir/$host/release"
ctx="$target_dir/deploy"
rm -rf "$ctx"
for image in hrc perception intent planner arm-driver ros2; do
  if [ "$image" = hrc ]; then bin=hrc; else bin=hrc-$image; fi
  dir="$ctx/$image"
  mkdir -p "$dir/rootfs/etc" "$dir/rootfs/tmp"
  chmod 1777 "$dir/rootfs/tmp"
  # Where `hrc record` writes in the compose stack: a named volume takes this directory's mode.
  if [ "$image" = hrc ]; then mkdir -p "$dir/rootfs/recordings" && chmod 1777 "$dir/rootfs/recordings"; fi
  # Where the arm driver keeps its e-stop latch (a named volume in the compose stack).
  if [ "$image" = arm-driver ]; then mkdir -p "$dir/rootfs/var/lib/hrc" && chmod 1777 "$dir/rootfs/var/lib/hrc"; fi
  # The bridge's names on the ROS 2 side, the defaults (a lab mounts its own over it).
  if [ "$image" = ros2 ]; then cp deploy/ros2/ros2.toml "$dir/"; fi
  # Static glibc resolves names itself (files, dns); say so, so /etc/hosts is read first.
  printf 'hosts: files dns\n' > "$dir/rootfs/etc/nsswitch.conf"
  cp "$bins/$bin" "$dir/"
  name=$bin:$tag
  # The legacy builder warns that it is deprecated on every build: show its output only on failure.
  if ! log=$(docker build --quiet --build-arg BASE="$base" -t "$name" \
      -f "deploy/docker/$image.Dockerfile" "$dir" 2>&1); then
    printf '%s\n' "$log" >&2
    exit 1
  fi
  printf '%-24s %s\n' "$name" "$(docker image inspect -f '{{.Size}}' "$name" | awk '{printf "%.1f MB", $1/1e6}')"
done
done_at=$(date +%s.%N)
awk -v a="$started" -v b="$compiled" -v c="$done_at" \
  'BEGIN { printf "compile %.1f s, images %.1f s\n", b - a, c - b }'
