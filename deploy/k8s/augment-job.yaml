# The augment stage on Kubernetes: an Indexed Job runs one shard per pod (shard index =
# $JOB_COMPLETION_INDEX), then a second Job, created suspended, does the merge once every shard has
# completed (Kubernetes has no job-to-job dependency). See deploy/k8s/README.md.
#
# Before applying: the PersistentVolumeClaim `neuromorph-runs` holds the pipeline TOML at
# /data/pipeline.toml and the run folder /data/run with the earlier stages done (generate,
# preprocess, train). ReadWriteMany, so that pods on different nodes share it; every shard writes
# its own per-item ledger files with atomic renames, so concurrent shards do not clash.
#
# Keep in step when editing:
#   - SHARDS == completions (the pods cannot read `completions` from their spec);
#   - RAYON_NUM_THREADS == the cpu request/limit, the same in both Jobs: the output bytes depend on
#     the thread count, and the merge may redo missing items.
apiVersion: batch/v1
kind: Job
metadata:
  name: neuromorph-augment
  labels: {app: neuromorph, stage: augment}
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimit: 4          # retries over all indexes; a retried shard reuses its finished items
  template:
    metadata:
      labels: {app: neuromorph, stage: augment}
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: neuromorph:latest   # any image with the `neuromorph` binary on PATH
          command: ["/bin/sh", "-c"]
          args:
            - >-
              exec neuromorph run "$PIPELINE" --out "$RUN_DIR" --only "$STAGE"
              --shard "$JOB_COMPLETION_INDEX/$SHARDS"
          env:
            - {name: PIPELINE, value: /data/pipeline.toml}
            - {name: RUN_DIR, value: /data/run}
            - {name: STAGE, value: augment}
            - {name: SHARDS, value: "4"}
            - {name: RAYON_NUM_THREADS, value: "2"}
          resources:
            requests: {cpu: "2", memory: 2Gi}
            limits: {cpu: "2", memory: 4Gi}
          volumeMounts:
            - {name: runs, mountPath: /data}
      volumes:
        - name: runs
          persistentVolumeClaim: {claimName: neuromorph-runs}
---
# The merge: the same stage without --shard. It reuses the shards' items, redoes any that is
# missing, writes augment/poses.csv and the other combined files; exit 1 when items failed.
# Created suspended; start it after the Indexed Job is complete:
#   kubectl patch job neuromorph-augment-merge --type=merge -p '{"spec":{"suspend":false}}'
apiVersion: batch/v1
kind: Job
metadata:
  name: neuromorph-augment-merge
  labels: {app: neuromorph, stage: augment-merge}
spec:
  suspend: true
  completions: 1
  backoffLimit: 1
  template:
    metadata:
      labels: {app: neuromorph, stage: augment-merge}
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: neuromorph:latest
          command: ["/bin/sh", "-c"]
          args: ['exec neuromorph run "$PIPELINE" --out "$RUN_DIR" --only "$STAGE"']
          env:
            - {name: PIPELINE, value: /data/pipeline.toml}
            - {name: RUN_DIR, value: /data/run}
            - {name: STAGE, value: augment}
            - {name: RAYON_NUM_THREADS, value: "2"}
          resources:
            requests: {cpu: "2", memory: 2Gi}
            limits: {cpu: "2", memory: 4Gi}
          volumeMounts:
            - {name: runs, mountPath: /data}
      volumes:
        - name: runs
          persistentVolumeClaim: {claimName: neuromorph-runs}
