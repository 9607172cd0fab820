#!/usr/bin/env bash
# Installs Debian's chromium for the browser tests. Playwright is pointed at /usr/bin/chromium;
# `playwright install` is never run (it downloads a browser build, which this network refuses).
set -euo pipefail
if [ -x /usr/bin/chromium ]; then exit 0; fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
$SUDO apt-get update -q
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q chromium
