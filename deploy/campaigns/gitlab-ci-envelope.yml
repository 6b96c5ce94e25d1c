# The envelope campaign (envelope.toml, 15 runs) in GitLab CI: `parallel: 3` runs three copies of
# the shard job and sets CI_NODE_INDEX (1..3) and CI_NODE_TOTAL (3), which `--shard auto` reads;
# the merge job takes the shards' artifacts. Include it from .gitlab-ci.yml:
#
#   include: { local: deploy/campaigns/gitlab-ci-envelope.yml }
#
# What to adapt: the image (one with Rust, or a prebuilt image of this repo: then drop the
# build), `parallel` (the number of shards), the runner's CPUs (the node wants 2 for its latency
# criteria). GitHub Actions has no such variables: give them from a matrix instead, e.g.
#   strategy: { matrix: { shard: [1, 2, 3] } }
#   env: { CI_NODE_INDEX: "${{ matrix.shard }}", CI_NODE_TOTAL: "3" }
# A shard that completed with a failed criterion exits 2 and is counted done here (its evidence
# is written); the merge job gives the verdict: 0 pass, 2 a failed criterion, 1 a run that could
# not complete or a shard missing (named).
stages: [hil, merge]

hil-envelope:
  stage: hil
  image: rust:1.95
  parallel: 3
  script:
    - cargo build --release -p nav-node -p sim-feeder
    - target/release/sim-feeder --quiet hil --campaign deploy/campaigns/envelope.toml
      --shard auto --out runs/envelope/shard-$CI_NODE_INDEX || [ $? -eq 2 ]
  artifacts:
    when: always
    paths: [runs/envelope/]

merge-envelope:
  stage: merge
  image: rust:1.95
  needs: [hil-envelope]
  script:
    - cargo build --release -p sim-feeder
    - target/release/sim-feeder hil merge --out runs/envelope/merged runs/envelope/shard-*
  artifacts:
    when: always
    paths: [runs/envelope/merged/]
