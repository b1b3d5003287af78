#!/usr/bin/env bash
# Start one group of dist_tlc actors on each of several hosts over ssh, for a learner that is
# already running (docs/cluster.md). Each host gets its own actor ids and one parameter stream
# (its forwarder); the learner's address must be reachable from every host.
#
#   launch/ssh_actors.sh --learner tcp://10.0.0.1:5555 --config a3c_tuned --workers 14 \
#       --keys keys/ --hosts "node2 node3 node4" [--first-id 2] [--python /opt/venv/bin/python] [-- --set K=V ...]
#
# --first-id: the first actor id on the first host (the learner's own actors use 0..W-1, so pass
# its --workers). Every host needs dist_tlc installed (the same version as the learner's) and
# the config: a shipped name (a3c_tuned) or a path that exists on that host. --keys copies the
# key folder (without server.key_secret) to ~/.dist_tlc_keys on each host and points the actors
# at it: a host's own keys (KEYS/clients/HOST/, from `dist-tlc keys KEYS --client HOST`) where
# they exist, else the shared client keys. Logs: ~/dist_tlc_actors.log on each host; stop them with `pkill -f dist_tlc-actor` there,
# or just stop the learner (its stop broadcast ends every actor).
set -euo pipefail

usage() { sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'; exit 2; }
die() { echo "ssh_actors.sh: $*" >&2; exit 2; }

learner="" config="" workers="" keys="" hosts="" first_id=0 python="python3"
extra=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --learner) learner="$2"; shift 2 ;;
    --config) config="$2"; shift 2 ;;
    --workers) workers="$2"; shift 2 ;;
    --keys) keys="$2"; shift 2 ;;
    --hosts) hosts="$2"; shift 2 ;;
    --first-id) first_id="$2"; shift 2 ;;
    --python) python="$2"; shift 2 ;;
    -h|--help) usage ;;
    --) shift; extra=("$@"); break ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
done
[[ -n "$learner" && -n "$config" && -n "$workers" && -n "$hosts" ]] || usage
[[ "$learner" =~ ^tcp://[^:]+:[0-9]+$ ]] || die "--learner '$learner': expected tcp://HOST:PORT (the learner's data port)"
[[ "$workers" =~ ^[0-9]+$ && "$workers" -ge 1 ]] || die "--workers '$workers': expected a positive integer"
[[ "$first_id" =~ ^[0-9]+$ ]] || die "--first-id '$first_id': expected an integer >= 0"
read -r -a host_list <<< "$hosts"
key_src() {  # the keys host $1 gets: its own (dist-tlc keys KEYS --client HOST), else the shared ones
  if [[ -d "$keys/clients/$1" ]]; then echo "$keys/clients/$1"; else echo "$keys"; fi
}
if [[ -n "$keys" ]]; then
  for host in "${host_list[@]}"; do
    src=$(key_src "$host")
    for f in server.key client.key client.key_secret; do
      [[ -f "$src/$f" ]] || die "--keys $keys: no $f there for $host (in $src; make keys with: dist-tlc keys $keys, or dist-tlc keys $keys --client $host)"
    done
  done
fi

total=$(( first_id + workers * ${#host_list[@]} ))
offset=$first_id
for host in "${host_list[@]}"; do
  keys_set=()
  if [[ -n "$keys" ]]; then
    ssh "$host" 'mkdir -p ~/.dist_tlc_keys && chmod 700 ~/.dist_tlc_keys'
    src=$(key_src "$host")
    scp -q "$src/server.key" "$src/client.key" "$src/client.key_secret" "$host:.dist_tlc_keys/"
    keys_set=(--set "transport.keys_dir=\"\$HOME/.dist_tlc_keys\"")
  fi
  cmd=("$python" -m dist_tlc train --config "$config" --connect "$learner" --workers "$workers"
       --actor-id-offset "$offset" --total-actors "$total" "${keys_set[@]}" "${extra[@]}")
  # printf %q quotes each word for the remote shell; $HOME in keys_dir is expanded there
  remote=$(printf '%q ' "${cmd[@]}" | sed 's/\\\$HOME/$HOME/g')
  echo "$host: actors $offset..$(( offset + workers - 1 ))"
  ssh "$host" "nohup $remote > ~/dist_tlc_actors.log 2>&1 < /dev/null &"
  offset=$(( offset + workers ))
done
echo "started $(( total - first_id )) actors on ${#host_list[@]} hosts (ids $first_id..$(( total - 1 )))"
