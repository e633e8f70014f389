# A Ray cluster for the ablation suite: `ray up deploy/ray-cluster.yaml` starts it (docs/performance.md,
# "On a Ray cluster"), `ray attach` / `ray exec` run the suite on the head, `ray down` stops it.
#
# This example uses Ray's on-premise provider: machines you already have, reachable over SSH, with
# Python 3.10+ on each. Put their addresses below; for a cloud provider (aws, gcp, azure) replace
# `provider` and `auth` with that provider's keys (Ray's cluster launcher documents them) and keep the rest.
#
# Every node needs the same evaltool and the same built benchmarks at the same path: the units name
# their scenes by the head's datasets path. `evaltool datasets build` is deterministic (seeded), so
# building on each node (setup_commands below) gives identical files; a shared filesystem mounted at
# the same path on every node works as well.
cluster_name: evaltool-ablations

provider:
  type: local
  head_ip: 10.0.0.10            # the head: runs the driver (`evaltool ablate`) and takes units too
  worker_ips: [10.0.0.11, 10.0.0.12, 10.0.0.13]

auth:
  ssh_user: ubuntu
  ssh_private_key: ~/.ssh/id_ed25519

# on-premise: every listed machine is a worker node, none are added or removed
idle_timeout_minutes: 5

# the checkout, copied to every node at the same path
file_mounts:
  "~/evaltool": "."
rsync_exclude: [".venv", "datasets/build", "reports/out", ".git"]

setup_commands:
  - cd ~/evaltool && python3 -m venv .venv && .venv/bin/pip install -q -e '.[all]'
  - cd ~/evaltool && EVALTOOL_DATASETS=$HOME/evaltool/datasets/build .venv/bin/evaltool datasets build

# one CPU per ablation unit: Ray counts each node's cores itself
head_start_ray_commands:
  - ~/evaltool/.venv/bin/ray stop
  - ulimit -n 65536; ~/evaltool/.venv/bin/ray start --head --port=6379 --include-dashboard=false --disable-usage-stats --autoscaling-config=~/ray_bootstrap_config.yaml
worker_start_ray_commands:
  - ~/evaltool/.venv/bin/ray stop
  - ulimit -n 65536; ~/evaltool/.venv/bin/ray start --address=$RAY_HEAD_IP:6379 --disable-usage-stats

# then, on the head (`ray attach deploy/ray-cluster.yaml`):
#   cd ~/evaltool && make ablations EXECUTOR=ray ADDRESS=127.0.0.1:6379
