#!/usr/bin/env bash
# Fetches what a GPU machine without a Vulkan loader needs beside the
# release binary into .gl/ (ignored by git): the Debian loader package,
# unpacked there by benches/gpu-check.sh. Run once here; then carry
# `target/release/wgsph` and `.gl` to the device machine.
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p .gl /tmp/wgsph-apt/partial
o=(-oAPT::Architecture=amd64 -oAPT::Architectures=amd64 -oDir::State::Lists=/tmp/wgsph-apt)
apt-get "${o[@]}" update -qq
(cd .gl && apt-get "${o[@]}" download libvulkan1)
ls -l .gl
