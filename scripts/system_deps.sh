#!/usr/bin/env bash
# open3d's wheel needs Debian's libusb-1.0-0 at import. Install it when missing
# and we are root; otherwise say what to install.
set -euo pipefail
if ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then
  exit 0
fi
if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null; then
  echo "installing libusb-1.0-0 (needed by open3d)"
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q libusb-1.0-0 >/dev/null 2>&1 || {
    apt-get update -q >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -q libusb-1.0-0 >/dev/null; }
else
  echo "error: open3d needs the system library libusb-1.0 (Debian/Ubuntu: sudo apt-get install libusb-1.0-0)" >&2
  exit 1
fi
