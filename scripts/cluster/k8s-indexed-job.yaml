# edgegrasp on Kubernetes: an Indexed Job of N shards (the shard index from
# JOB_COMPLETION_INDEX) writing to a shared volume, then a merge Job.
#   kubectl apply -f scripts/cluster/k8s-indexed-job.yaml   # the shards
#   kubectl wait --for=condition=complete job/edgegrasp-shards --timeout=6h
#   kubectl apply -f scripts/cluster/k8s-merge-job.yaml     # the merge
# Set N in three places below (completions, parallelism, --shard auto/N) and
# the image to where you pushed scripts/cluster/Dockerfile's build. The
# PersistentVolumeClaim `edgegrasp-runs` (ReadWriteMany) must exist.
apiVersion: batch/v1
kind: Job
metadata:
  name: edgegrasp-shards
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimit: 4
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: edgegrasp:latest
          resources:
            requests: { cpu: "2", memory: 4Gi }
            limits: { cpu: "2", memory: 4Gi }
          command: ["/bin/sh", "-c"]
          args:
            - >-
              exec edgegrasp eval --suite scenes/nightly.toml
              --out /runs/shard_${JOB_COMPLETION_INDEX} --shard auto/4 --jobs 2 --resume
          volumeMounts:
            - { name: runs, mountPath: /runs }
      volumes:
        - name: runs
          persistentVolumeClaim: { claimName: edgegrasp-runs }
