#!/usr/bin/env bash
# Whole-process start-up figures (issue 9): the median wall time of N runs (default 10)
# of each command, from the repository root with the installed `openral`.
#   bash benchmarks/startup.sh [N]
# Cold cache = a new empty OPENRAL_CACHE_DIR for every run (MuJoCo is imported and the
# MJCF compiled); warm = one folder filled by a first, untimed run. Prints one line per
# command and the load average, since the figures depend on what else the machine does.
set -euo pipefail
cd "$(dirname "$0")/.."
runs="${1:-10}"
export MUJOCO_GL="${MUJOCO_GL:-egl}"
scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT

# median of N runs of "$@" in ms; CACHE_MODE=cold gives each run a fresh cache folder
median_ms() {
    local times=() i start end
    for ((i = 0; i < runs; i++)); do
        if [[ "${CACHE_MODE:-}" == cold ]]; then
            export OPENRAL_CACHE_DIR="$scratch/cold-$i"
        fi
        start=$(date +%s%N)
        "$@" >/dev/null 2>&1 || true
        end=$(date +%s%N)
        times+=($(((end - start) / 1000)))
    done
    printf '%s\n' "${times[@]}" | sort -n | awk '{a[NR]=$1} END {
        m = (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2; printf "%.0f", m / 1000 }'
}

row() {  # label, then the command
    local label="$1"; shift
    printf '%-58s %6s ms\n' "$label" "$(median_ms "$@")"
}

echo "openral start-up, median of $runs runs (whole process, wall clock)"
export OPENRAL_CACHE_DIR="$scratch/warm"
openral plan --robot panda_mobile --format json >/dev/null  # fills the warm cache
row "python -c 'import mujoco'  (for scale)" python -c "import mujoco"
row "openral --help" openral --help
row "openral lint --help" openral lint --help
row "openral plan --robot panda_mobile --format json  (warm)" \
    openral plan --robot panda_mobile --format json
row "openral lint robots/  (warm)" openral lint robots/
CACHE_MODE=cold row "openral plan --robot panda_mobile --format json  (cold)" \
    openral plan --robot panda_mobile --format json
CACHE_MODE=cold row "openral lint robots/  (cold)" openral lint robots/
echo "load: $(uptime | sed 's/.*load average/load average/')  cpus: $(nproc)"
