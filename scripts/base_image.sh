#!/usr/bin/env bash
# Build a local stand-in for docker.io/library/python:3.11-slim with debootstrap, for machines where no
# container registry can be reached (see the README's "Deployment" section). Does nothing if the image exists.
# Needs root, podman and debootstrap. Podman settings come from CONTAINERS_CONF (set by the caller).
set -euo pipefail

IMAGE=docker.io/library/python:3.11-slim

if podman image exists "$IMAGE"; then
    echo "base image $IMAGE already present"
    exit 0
fi

# the mirror the host's own apt sources name: no host is hard-coded here
sources=$(ls /etc/apt/sources.list /etc/apt/sources.list.d/*.list /etc/apt/sources.list.d/*.sources 2>/dev/null || true)
# shellcheck disable=SC2086
mirror=$(grep -hoE '^(URIs:|deb)[[:space:]]+[^[:space:]]+' $sources 2>/dev/null | awk '{print $2}' \
    | grep -E '^https?://.*/debian/?$' | head -n 1 || true)
if [ -z "$mirror" ]; then
    echo "base_image.sh: no Debian mirror found in /etc/apt/sources.list{,.d/}" >&2
    exit 1
fi

rootfs=$(mktemp -d /var/tmp/python-slim-rootfs.XXXXXX)
trap 'rm -rf "$rootfs"' EXIT
echo "debootstrap bookworm from $mirror into $rootfs"
debootstrap --variant=minbase --include=python3,python3-venv,python3-pip,ca-certificates \
    bookworm "$rootfs" "$mirror" >"$rootfs.log" 2>&1 || { tail -n 20 "$rootfs.log" >&2; exit 1; }
rm -f "$rootfs.log"
# pip inside an image build must trust what the host trusts
if compgen -G '/usr/local/share/ca-certificates/*.crt' >/dev/null; then
    cp /usr/local/share/ca-certificates/*.crt "$rootfs/usr/local/share/ca-certificates/"
    chroot "$rootfs" update-ca-certificates >/dev/null
fi
# the official image lets pip install into the system Python, and has `python`
rm -f "$rootfs"/usr/lib/python3.*/EXTERNALLY-MANAGED
ln -sf python3 "$rootfs/usr/bin/python"
rm -rf "$rootfs"/var/cache/apt/archives/*.deb "$rootfs"/var/lib/apt/lists/*
tar -C "$rootfs" -c . | podman import --change 'ENV LANG=C.UTF-8' --change 'CMD ["python3"]' - "$IMAGE"
echo "built $IMAGE"
