# The envelope campaign (envelope.toml, 15 runs) as a Kubernetes Indexed Job of 3 shards, then
# one merge. Each pod runs `sim-feeder hil --campaign ... --shard auto`: the shard index comes
# from JOB_COMPLETION_INDEX (set by Kubernetes for an Indexed Job), the count from
# JOB_COMPLETIONS (set below; keep it equal to `completions`).
#
#   kubectl apply -f deploy/campaigns/kubernetes-envelope.yaml
#   kubectl wait --for=condition=complete --timeout=30m job/nav-hil-envelope
#   kubectl apply -f deploy/campaigns/kubernetes-envelope-merge.yaml   # after the shards
#   kubectl logs job/nav-hil-envelope-merge     # the summary; exit code 0 pass, 2 a failed criterion
#
# What to adapt:
# - image: an image of this repository with `cargo build --release -p nav-node -p sim-feeder`
#   done, working directory at the repository root (so deploy/config/nav-node.toml and
#   models/flight/ resolve as in a checkout).
# - the results volume: any ReadWriteMany claim (NFS, CephFS, ...) the merge job also mounts;
#   each shard writes its own folder, results/envelope/shard-<index>.
# - completions / parallelism / JOB_COMPLETIONS: the number of shards (at most the campaign's
#   runs; more shards than runs leaves some empty, which merge accepts).
# - resources: the node runs one frame at a time and wants 2 CPUs per pod to keep its latency;
#   latency criteria (max_p99_us, max_deadline_misses) depend on the node's CPU.
# - /dev/shm: iceoryx2 keeps the frames in shared memory; a container's default 64 MiB is too
#   small, hence the memory-backed emptyDir.
# A shard that completed with a failed criterion exits 2: the wrapper counts it as done (its
# evidence is written), so Kubernetes does not retry it and the merge gives the verdict; any
# other failure (exit 1: the node died, bad input) fails the pod.
apiVersion: batch/v1
kind: Job
metadata:
  name: nav-hil-envelope
spec:
  completionMode: Indexed
  completions: 3
  parallelism: 3
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: registry.example.com/nav/hil:latest   # adapt
          workingDir: /opt/nav
          env:
            - name: JOB_COMPLETIONS
              value: "3"                                # = completions
          command: ["/bin/sh", "-c"]
          args:
            - >-
              target/release/sim-feeder --quiet hil
              --campaign deploy/campaigns/envelope.toml --shard auto
              --out /results/envelope/shard-${JOB_COMPLETION_INDEX}
              || [ $? -eq 2 ]
          resources:
            requests: { cpu: "2", memory: 2Gi }
            limits: { cpu: "2", memory: 4Gi }
          volumeMounts:
            - { name: results, mountPath: /results }
            - { name: shm, mountPath: /dev/shm }
      volumes:
        - name: results
          persistentVolumeClaim: { claimName: nav-hil-results }   # adapt
        - name: shm
          emptyDir: { medium: Memory, sizeLimit: 1Gi }
