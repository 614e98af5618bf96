#!/usr/bin/env bash
# A real Slurm test of the scale-out path: installs Debian's Slurm and munge if missing (root),
# starts a one-node cluster on localhost (munged, slurmctld, slurmd; configuration in
# scripts/slurm/), submits the tiny build as a 4-task job array plus the dependent finalize
# job through `langshape slurm --submit`, waits for both (bounded), and checks that every file
# outside _state/ is byte-identical to a one-process build of the same manifest. Then it
# drops one committed shard: finalize must refuse naming it, and `sbatch --array=2` must
# re-run rank 2 alone, redo only that shard and give the same bytes. The cluster is torn down
# on exit. If Slurm cannot be installed or started, it says why and FAILS (non-zero).
# Runs in ~1-1.5 min on 2 cores once Slurm is installed (apt-get adds ~20-60 s).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
WAIT_S=${LANGSHAPE_SLURM_WAIT_S:-900}
# LANGSHAPE_SLURM_MANIFEST: another manifest to build (CI uses its bench's 16-object one).
MANIFEST=${LANGSHAPE_SLURM_MANIFEST:-manifests/tiny.toml}
WORKERS=4
started=$(date +%s)

die() {
    echo "slurm_test: FAIL: $*" >&2
    exit 1
}
say() { echo "slurm_test: [$(($(date +%s) - started))s] $*"; }

# --- Slurm and munge ------------------------------------------------------------------------
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null \
    || ! command -v sbatch >/dev/null || ! command -v munged >/dev/null; then
    [ "$(id -u)" = 0 ] || die "Slurm is not installed and this is not root: cannot apt-get install slurm-wlm munge"
    command -v apt-get >/dev/null || die "Slurm is not installed and there is no apt-get"
    say "installing slurm-wlm and munge (apt-get)"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq >/dev/null || die "apt-get update failed (no network to the Debian mirror?)"
    apt-get install -y -qq slurm-wlm munge >/dev/null || die "apt-get install slurm-wlm munge failed"
fi
[ "$(id -u)" = 0 ] || die "starting slurmd needs root (it launches jobs as their owner)"
say "$(slurmctld -V)"

# --- the release binary the jobs run --------------------------------------------------------
# (LANGSHAPE_SLURM_SKIP_BUILD=1 uses the binary already there, e.g. while a neighbouring
# crate does not compile.)
BIN=$ROOT/target/release/langshape
if [ -z "${LANGSHAPE_SLURM_SKIP_BUILD:-}" ]; then
    cargo build --release -p langshape --quiet || die "cargo build --release -p langshape failed"
fi
[ -x "$BIN" ] || die "$BIN is missing after the build"

# --- a scratch cluster ----------------------------------------------------------------------
RUN=$(mktemp -d /tmp/langshape-slurm.XXXXXX)
chmod 700 "$RUN"
mkdir -p "$RUN/munge" "$RUN/state" "$RUN/spool" "$RUN/log"
chmod 700 "$RUN/munge"
export SLURM_CONF=$RUN/slurm.conf
jobs_submitted=""

show_logs() {
    for f in "$RUN"/log/*.log "$RUN"/munge/munged.log; do
        [ -f "$f" ] && { echo "---- tail $f"; tail -n 30 "$f"; }
    done
    f=$RUN/slurm-build/_state/quarantine.jsonl
    [ -s "$f" ] && { echo "---- head $f"; head -n 5 "$f"; }
    for f in "$RUN"/slurm-build/_state/slurm/logs/*; do
        [ -f "$f" ] && { echo "---- $f"; tail -n 40 "$f"; }
    done
    return 0
}

teardown() {
    rc=$?
    set +e
    if [ -n "$jobs_submitted" ]; then scancel $jobs_submitted 2>/dev/null; fi
    [ "$rc" = 0 ] || show_logs
    for p in slurmd slurmctld; do
        if [ -f "$RUN/$p.pid" ]; then
            pid=$(cat "$RUN/$p.pid")
            kill "$pid" 2>/dev/null
            for _ in $(seq 1 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.2; done
            kill -9 "$pid" 2>/dev/null
        fi
    done
    if [ -f "$RUN/munge/munged.pid" ]; then kill "$(cat "$RUN/munge/munged.pid")" 2>/dev/null; fi
    rm -rf "$RUN"
    echo "slurm_test: cluster torn down; $( [ "$rc" = 0 ] && echo PASS || echo FAIL ) after $(($(date +%s) - started))s"
    exit "$rc"
}
trap teardown EXIT

free_port() {
    local p
    for p in $(seq "$1" $(($1 + 200))); do
        if ! (exec 3<>"/dev/tcp/127.0.0.1/$p") 2>/dev/null; then echo "$p"; return; fi
    done
    die "no free TCP port from $1"
}
CTLD_PORT=$(free_port 16817)
SLURMD_PORT=$(free_port $((CTLD_PORT + 1)))
CPUS=$(nproc); [ "$CPUS" -gt 2 ] && CPUS=2
sed -e "s|@RUN@|$RUN|g" -e "s|@CTLD_PORT@|$CTLD_PORT|g" -e "s|@SLURMD_PORT@|$SLURMD_PORT|g" \
    -e "s|@CPUS@|$CPUS|g" scripts/slurm/slurm.conf >"$SLURM_CONF"

say "starting munged"
dd if=/dev/urandom of="$RUN/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$RUN/munge/munge.key"
munged --force --socket="$RUN/munge/munge.socket" --key-file="$RUN/munge/munge.key" \
    --pid-file="$RUN/munge/munged.pid" --log-file="$RUN/munge/munged.log" \
    --seed-file="$RUN/munge/munged.seed" \
    || die "munged did not start (see $RUN/munge/munged.log)"
munge -S "$RUN/munge/munge.socket" -n | unmunge -S "$RUN/munge/munge.socket" >/dev/null \
    || die "munge round trip failed: munged is not usable"

say "starting slurmctld and slurmd (ports $CTLD_PORT, $SLURMD_PORT, $CPUS CPUs)"
slurmctld -i -f "$SLURM_CONF" || die "slurmctld did not start"
slurmd -N localhost -f "$SLURM_CONF" || die "slurmd did not start"
up=""
for _ in $(seq 1 60); do
    state=$(sinfo -h -N -n localhost -o %t 2>/dev/null || true)
    case "$state" in idle*|mix*|alloc*) up=1; break ;; esac
    sleep 1
done
[ -n "$up" ] || die "node localhost did not come up (sinfo: '${state:-no answer}'; slurmd: $(tail -n 3 "$RUN/log/slurmd.log" 2>/dev/null | tr '\n' ' '))"
say "cluster up: $(sinfo -h -o '%P %a %D %t')"

# --- reference: one process -----------------------------------------------------------------
# CI has just built $MANIFEST in one process with this binary (its bench's kept build);
# pointing LANGSHAPE_SLURM_REFERENCE at it saves a second identical build. It must be a
# finished build (dataset.json) that `status` accepts; anything else is built afresh.
REF=${LANGSHAPE_SLURM_REFERENCE:-}
if [ -n "$REF" ] && [ -f "$REF/dataset.json" ] && "$BIN" status "$REF" >/dev/null 2>&1; then
    say "one-process reference: $REF (already built by this binary)"
    ln -s "$(cd "$REF" && pwd)" "$RUN/one"
else
    say "one-process build of $MANIFEST"
    "$BIN" build "$MANIFEST" --out "$RUN/one" --quiet >/dev/null || die "the one-process build failed"
fi

# --- the Slurm build ------------------------------------------------------------------------
say "langshape slurm $MANIFEST --workers $WORKERS --submit"
out=$("$BIN" slurm "$MANIFEST" --out "$RUN/slurm-build" --workers "$WORKERS" --submit) \
    || die "langshape slurm --submit failed: $out"
echo "$out"
array=$(echo "$out" | sed -n 's/^submitted build array job \([0-9]*\) and finalize job \([0-9]*\).*/\1/p')
final=$(echo "$out" | sed -n 's/^submitted build array job \([0-9]*\) and finalize job \([0-9]*\).*/\2/p')
[ -n "$array" ] && [ -n "$final" ] || die "could not read the job ids from: $out"
jobs_submitted="$array $final"

deadline=$(($(date +%s) + WAIT_S))
last=0
while squeue -h -j "$array,$final" -o %i 2>/dev/null | grep -q .; do
    [ "$(date +%s)" -lt "$deadline" ] || die "jobs still queued or running after ${WAIT_S}s: $(squeue -h -j "$array,$final" -o '%i %T %r' | tr '\n' ';')"
    if [ $(($(date +%s) - last)) -ge 15 ]; then
        say "queue: $(squeue -h -j "$array,$final" -o '%i:%T' | tr '\n' ' ')"
        last=$(date +%s)
    fi
    sleep 2
done
jobs_submitted=""

# Every array task and the finalize job must have COMPLETED (exit 0).
states=$(scontrol -o show job "$array" | sed -n 's/.*JobId=\([0-9]*\) .*ArrayTaskId=\([0-9]*\) .*JobState=\([A-Z_]*\) .*ExitCode=\([0-9:]*\).*/task \2 \3 \4/p')
echo "$states"
[ "$(echo "$states" | grep -c ' COMPLETED 0:0$')" = "$WORKERS" ] \
    || die "not every array task completed: $states"
fstate=$(scontrol -o show job "$final" | sed -n 's/.*JobState=\([A-Z_]*\) .*ExitCode=\([0-9:]*\).*/\1 \2/p')
[ "$fstate" = "COMPLETED 0:0" ] || die "the finalize job ended as '$fstate'"
say "array job $array: $WORKERS tasks COMPLETED; finalize job $final COMPLETED"
[ -f "$RUN/slurm-build/dataset.json" ] || die "no dataset.json after finalize"
locks=$(ls "$RUN"/slurm-build/_state/ | grep -c "^lock\.rank-[0-9]*-of-$(printf %05d "$WORKERS")$" || true)
[ "$locks" = "$WORKERS" ] \
    || die "$locks per-rank lock files, not $WORKERS: the tasks did not run as $WORKERS ranks"

# --- byte-identical outside _state/ ---------------------------------------------------------
list() { (cd "$1" && find . -path ./_state -prune -o -type f -print | LC_ALL=C sort); }
[ "$(list "$RUN/one")" = "$(list "$RUN/slurm-build")" ] \
    || die "the file lists differ: $(diff <(list "$RUN/one") <(list "$RUN/slurm-build") | head -20 | tr '\n' ' ')"
n=0
while IFS= read -r f; do
    cmp -s "$RUN/one/$f" "$RUN/slurm-build/$f" || die "$f differs between the one-process and the Slurm build"
    n=$((n + 1))
done < <(list "$RUN/one")
[ "$n" -gt 0 ] || die "no files to compare"
say "$n files outside _state/ are byte-identical to the one-process build"

# --- a lost shard: finalize refuses naming it; `sbatch --array=2` re-runs rank 2 alone -------
SB=$RUN/slurm-build
rm "$SB/_state/render/shard-00002-of-00004.done.json" "$SB/dataset.json"
if msg=$("$BIN" finalize "$SB" 2>&1); then die "finalize succeeded with a missing render shard"; fi
echo "$msg" | grep -q 'shard-00002-of-00004 (render)' || die "finalize's refusal does not name the missing shard: $msg"
say "finalize refuses: $msg"
job=$(cd "$SB/_state/slurm" && timeout 300 sbatch --parsable --wait --array=2 build.sbatch) \
    || die "the resubmitted task 2 failed"
job=${job%%;*}
log=$SB/_state/slurm/logs/build-${job}_2.out
grep -Eq '^render +1 +0 ' "$log" || die "task 2 did not re-run exactly its render shard: $(cat "$log")"
grep -Eq '^label_transfer +0 +1 ' "$log" || die "task 2 did not skip its committed shards: $(cat "$log")"
"$BIN" finalize "$SB" >/dev/null || die "finalize after the resubmission failed"
while IFS= read -r f; do
    cmp -s "$RUN/one/$f" "$SB/$f" || die "$f differs after the resubmission"
done < <(list "$RUN/one")
say "resubmitted task 2 (job $job) re-ran only its lost shard; the result is still byte-identical"
