#!/bin/sh
# The speed-against-error report of the bundled benchmark scenes, in one folder: per scene,
# `srbf bench methods` (every method, spp levels, equal time, seeds; CSV, JSON, images), then
# tools/plot_study.py's figures and OUT_DIR/index.html, which ties them together.
#
#   tools/study.sh OUT_DIR           4, 16, 64 spp, 3 seeds, reference 2 x 1024 spp
#   tools/study.sh OUT_DIR --quick   4, 16 spp, 2 seeds, a quarter of the pixels, reference 2 x 128 spp
#   tools/study.sh OUT_DIR --full    also 256 and 1024 spp, reference 2 x 4096 spp (hours)
#
# Needs build/srbf (tools/build.sh) and python3-matplotlib (tools/setup.sh installs it).
set -eu
cd "$(dirname "$0")/.."
out=${1:?usage: tools/study.sh OUT_DIR [--quick|--full]}
mode=${2:-}
case "$mode" in
    --quick) opts="--spp 4,16 --seeds 2 --scale 0.25 --reference-spp 256" ;;
    --full) opts="--spp 4,16,64,256,1024 --seeds 3 --scale 0.5 --reference-spp 8192" ;;
    "") opts="--spp 4,16,64 --seeds 3 --scale 0.5 --reference-spp 2048" ;;
    *) echo "study.sh: unknown mode $mode (--quick or --full)" >&2; exit 2 ;;
esac
scenes="sphere_cayman_sun dragon_krylon_grace fig7_two_maps diffuse_control bunny_grace"
mkdir -p "$out"
for s in $scenes; do
    # shellcheck disable=SC2086
    build/srbf bench methods "scenes/$s.json" $opts --csv "$out/$s.csv" --json "$out/$s.json" --images "$out/$s"
    /usr/bin/python3 tools/plot_study.py "$out" --images "$out/$s" --crop auto
done
csvs="" jsons=""
for s in $scenes; do csvs="$csvs $out/$s.csv"; jsons="$jsons $out/$s.json"; done
# shellcheck disable=SC2086
/usr/bin/python3 tools/plot_study.py "$out" $csvs
# shellcheck disable=SC2086
/usr/bin/python3 tools/plot_study.py "$out" --report $jsons
