#!/bin/sh
# Runs every fuzz target in turn for SECONDS each (default 30), the riskiest five for RISKY_SECONDS
# (default 600), under nice, with the limits documented in fuzz/README.md. Logs go to fuzz/logs/.
# Usage: fuzz/run_all.sh [SECONDS] [RISKY_SECONDS] [TARGET...]
set -eu
cd "$(dirname "$0")"
seconds=${1:-30}
risky_seconds=${2:-600}
shift 2 2>/dev/null || shift $#
targets=${*:-"mcap ros1bag sqlite bfpc pcd lzf ply cdr_pointcloud2 cdr_image depth_png camera_yaml urdf config_toml timestamps_csv"}
[ -d corpus ] || python3 build_corpus.py
mkdir -p logs
for t in $targets; do
    case $t in
        mcap | ros1bag | sqlite | bfpc | pcd) time=$risky_seconds ;;
        *) time=$seconds ;;
    esac
    mkdir -p "corpus/$t"
    echo "$t: $time s"
    RUSTC_BOOTSTRAP=1 nice -n 19 cargo fuzz run -O "$t" "corpus/$t" -- \
        -max_len=1048576 -rss_limit_mb=2048 -malloc_limit_mb=1536 -timeout=10 \
        -max_total_time="$time" -print_final_stats=1 > "logs/$t.log" 2>&1 || echo "$t: FAILED (logs/$t.log)"
    grep -E "^stat::number_of_executed_units|^stat::peak_rss_mb|cov:" "logs/$t.log" | tail -3
done
