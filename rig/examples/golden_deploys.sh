#!/bin/sh
# Deployments from the command line on simulated rigs (virtual time): their
# logs and printed summaries, for a byte-for-byte comparison of two versions
# (see golden_runs.rs). Usage: golden_deploys.sh CARTPEND_RIG OUT_DIR
# (logs are named relative to OUT_DIR, so that two output folders compare alike).
R=$(realpath "$1"); OUT=$2; mkdir -p "$OUT"; cd "$OUT" || exit 1
run() { name=$1; shift; "$R" deploy --status-every 0 --log "$name.log" "$@" > "$name.out" 2>&1; echo "rc $?" >> "$name.out"; }
run plain --rig 'sim://?initial=0,0,0.05,0' --seconds 10
run faults --rig 'sim://?loss=0.05&jitter=0.002&seed=7&stall=0.5,0.03&stall=1.2,0.2' --seconds 5 --max-misses 1000
run spike --rig 'sim://?spike_at=1.0&spike_rad=0.5' --seconds 3
run disconnect --rig 'sim://?disconnect_at=1.5' --seconds 3
run link --rig 'sim://?link_loss=0.03&link_duplicate=0.1&link_jitter=0.004&link_corrupt=0.02&seed=3' --seconds 5
run malformed --rig 'sim://?malformed_at=2' --seconds 3
run track --rig 'sim://?initial=0,0,0.05,0' --seconds 6 --track-sine 0.15,1.5
run startup --rig 'sim://?initial=0.05,0,3.14159,0&assist=12&encoder_offset=1234&on=pivot_damping&set=effects.pivot_damping.pivot_damping_n_m_s_per_rad:0.1&on=angle_offset' --startup --seconds 4
run configured --rig 'sim://?initial=0,0,3.1,0&lift_at=25&encoder_offset=-77' --startup --homing configured --encoder-zero -77 --seconds 3
run range --rig 'sim://?initial=0,0,0.15,0' --angle-range 0.1 --policy lqr-current-filtered --seconds 3
for f in *.log; do "$R" log export "$f" --csv "${f%.log}.csv" > /dev/null; done
