#!/bin/sh
# Runs one fuzz target for SECS seconds (default 600) with the settings of
# TESTING.md, from fuzz/seeds/<target> into the working corpus
# fuzz/corpus/<target>, and keeps the log in fuzz/logs/<target>.log.
#   fuzz/run.sh TARGET [SECS]
set -eu
cd "$(dirname "$0")"
t=$1
secs=${2:-600}
case $t in
    wav) max_len=16384 ;;
    manifest) max_len=8192 ;;
    tracks_csv) max_len=16384 ;;
    c3d) max_len=16384 ;;
    model) max_len=65536 ;;
    gltf) max_len=16384 ;;
    obj) max_len=8192 ;;
    *) echo "unknown target $t" >&2; exit 2 ;;
esac
mkdir -p "corpus/$t" logs
nice -n 10 cargo +nightly fuzz run -O -a "$t" "corpus/$t" "seeds/$t" -- \
    -max_total_time="$secs" -rss_limit_mb=2048 -timeout=10 -max_len="$max_len" -print_final_stats=1 \
    > "logs/$t.log" 2>&1
