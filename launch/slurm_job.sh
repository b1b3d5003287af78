#!/usr/bin/env bash
# An example Slurm job: the learner (and its evaluator and a few actors) on the first node, one
# group of actors on every other node, each group with one parameter stream (docs/cluster.md).
# Adjust the #SBATCH lines, the venv and CONFIG to your cluster; submit with `sbatch launch/slurm_job.sh`.
#
#SBATCH --job-name=dist_tlc
#SBATCH --nodes=4
#SBATCH --ntasks-per-node=1
#SBATCH --cpus-per-task=16
#SBATCH --time=02:00:00
#SBATCH --output=dist_tlc_%j.out
set -euo pipefail

CONFIG=${CONFIG:-a3c_paper_scale}        # a shipped config name or a path visible on every node
MINUTES=${MINUTES:-100}                  # the learner's budget; actors stop with it
KEYS=${KEYS:-$HOME/dist_tlc_keys}        # made once with `dist-tlc keys $KEYS`, on a shared file system
PORT=${PORT:-5555}                       # data port; parameters on PORT+1 (open both between nodes)
VENV=${VENV:-$HOME/venvs/dist_tlc}
source "$VENV/bin/activate"

mapfile -t nodes < <(scontrol show hostnames "$SLURM_JOB_NODELIST")
learner_node=${nodes[0]}
per_node=$(( SLURM_CPUS_PER_TASK - 1 ))  # one core per actor; one left for the forwarder and the OS
local_workers=$(( SLURM_CPUS_PER_TASK - 3 ))  # on the learner's node: the learner and the evaluator need cores
total=$(( local_workers + per_node * (${#nodes[@]} - 1) ))
[[ -f "$KEYS/server.key" ]] || dist-tlc keys "$KEYS"

srun --nodes=1 --ntasks=1 -w "$learner_node" \
  dist-tlc train --config "$CONFIG" --workers "$local_workers" --max-minutes "$MINUTES" \
    --run-dir "runs/slurm_${SLURM_JOB_ID}" \
    --set transport.host='"0.0.0.0"' --set transport.data_port="$PORT" --set transport.keys_dir="\"$KEYS\"" \
    --set train.workers="$local_workers" &
learner_pid=$!
sleep 30  # the learner binds its ports; actors that come earlier just retry

offset=$local_workers
for node in "${nodes[@]:1}"; do
  srun --nodes=1 --ntasks=1 -w "$node" \
    dist-tlc train --config "$CONFIG" --connect "tcp://$learner_node:$PORT" --workers "$per_node" \
      --actor-id-offset "$offset" --total-actors "$total" --set transport.keys_dir="\"$KEYS\"" &
  offset=$(( offset + per_node ))
done
wait "$learner_pid"  # the learner's stop broadcast ends every actor group
wait
