#!/usr/bin/env bash
# Install flexobs with its test tools and run the whole test suite.
#
#   bash scripts/run_tests.sh [pytest options]
#
# Outside a virtual environment it makes one in .venv. The browser tests need Chromium: on a
# Debian or Ubuntu machine the script installs the `chromium` package when it is missing
# (as root, or through sudo). Every test always runs (there is no separate slow set); the
# browser tests skip with a reason when Chromium is missing, except with CI=true, where they
# fail.
set -euo pipefail
cd "$(dirname "$0")/.."

if [ -z "${VIRTUAL_ENV:-}" ]; then
  python3 -m venv .venv
  # shellcheck disable=SC1091
  . .venv/bin/activate
fi
python -m pip install --quiet --upgrade pip
python -m pip install --quiet -e ".[test]"

if ! command -v chromium >/dev/null 2>&1 && command -v apt-get >/dev/null 2>&1; then
  echo "installing Chromium for the browser tests"
  if [ "$(id -u)" -eq 0 ]; then sudo_cmd=""; else sudo_cmd="sudo"; fi
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq chromium >/dev/null
fi

python -m pytest "$@"
