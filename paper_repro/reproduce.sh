#!/bin/sh
# Regenerate every committed result in paper_repro/results/ (resumable: run it again after an
# interruption). Extra options go to `covtsp repro all`, e.g. --jobs 4 or --scheduler tcp://host:8786.
# Quick check (<= 2 min per experiment, written to paper_repro/results/quick/): sh paper_repro/reproduce.sh --quick
set -e
cd "$(dirname "$0")/.."
exec covtsp repro all "$@"
