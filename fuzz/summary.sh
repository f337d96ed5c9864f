#!/bin/sh
# Prints one Markdown table row per fuzz log in fuzz/logs/: target,
# seconds, executions, exec/s, final coverage (cov = edges, ft = features),
# corpus (files / bytes as libFuzzer last printed it), peak RSS, and
# whether the run ended in a crash.
cd "$(dirname "$0")"
for log in logs/*.log; do
    t=$(basename "$log" .log)
    runs=$(sed -n 's/^Done \([0-9]*\) runs in \([0-9]*\) second.*/\1 \2/p' "$log")
    rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log")
    rss=$(sed -n 's/^stat::peak_rss_mb: *//p' "$log")
    last=$(grep -E '^#[0-9]+' "$log" | tail -n 1)
    cov=$(echo "$last" | sed -n 's/.*cov: \([0-9]*\) ft: \([0-9]*\) corp: \([^ ]*\).*/\1 | \2 | \3/p')
    crash=$(grep -c 'Test unit written' "$log")
    echo "| $t | ${runs#* } | ${runs% *} | $rate | $cov | $rss MB | $crash |"
done
