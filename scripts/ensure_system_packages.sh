#!/usr/bin/env bash
# Install the Debian packages named on the command line when missing (as root),
# or stop with one line naming the package. Used by the Makefile.
set -euo pipefail
missing=()
for pkg in "$@"; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
done
[ ${#missing[@]} -eq 0 ] && exit 0
if [ "$(id -u)" -ne 0 ]; then
  echo "missing system package(s): ${missing[*]} (install with: sudo apt-get install ${missing[*]})" >&2
  exit 1
fi
echo "installing system package(s): ${missing[*]}"
apt-get update -qq >/dev/null
DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
