# The merge of kubernetes-envelope.yaml's shards: one campaign.json, summary and campaign report
# in results/envelope/merged (each run's report stays in its shard's folder and is linked).
# Refuses, naming them, shards of another campaign file, a run in two shards, and runs in none
# (a shard that failed or was not given): exit 1. Adapt the image and the claim as there, and
# the shard list to the number of shards.
apiVersion: batch/v1
kind: Job
metadata:
  name: nav-hil-envelope-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: registry.example.com/nav/hil:latest   # adapt
          workingDir: /opt/nav
          command: ["/bin/sh", "-c"]
          args:
            - >-
              target/release/sim-feeder hil merge --out /results/envelope/merged
              /results/envelope/shard-0 /results/envelope/shard-1 /results/envelope/shard-2
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim: { claimName: nav-hil-results }   # adapt
