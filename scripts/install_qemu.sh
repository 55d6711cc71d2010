#!/usr/bin/env bash
# QEMU's user-mode x86-64 emulator, version 10 (Debian 12's own 7.2 crashes in numpy's code
# under pybullet), from bookworm-backports: scripts/check_emulated_cpu.py and its test run the
# pipeline's kernels under another CPU model with it. Root on Debian 12 only; exits 1 otherwise.
set -euo pipefail
if command -v qemu-x86_64 >/dev/null && qemu-x86_64 --version | grep -qE 'version (1[0-9]|[2-9][0-9])\.'; then
  exit 0
fi
if [ "$(id -u)" != "0" ] || ! grep -q 'VERSION_CODENAME=bookworm' /etc/os-release 2>/dev/null; then
  echo "qemu-user 10: install it from your distribution (Debian 12: bookworm-backports)" >&2
  exit 1
fi
echo "installing qemu-user from bookworm-backports (the emulated-CPU check)"
echo "deb http://deb.debian.org/debian bookworm-backports main" > /etc/apt/sources.list.d/streetloc-backports.list
apt-get update -q >/dev/null
DEBIAN_FRONTEND=noninteractive apt-get install -y -q -t bookworm-backports qemu-user >/dev/null
qemu-x86_64 --version | head -1
