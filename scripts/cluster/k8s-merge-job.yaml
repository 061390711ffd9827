# The merge of the edgegrasp-shards Indexed Job (see k8s-indexed-job.yaml):
# run it once that Job is complete; the merged run is /runs/merged.
apiVersion: batch/v1
kind: Job
metadata:
  name: edgegrasp-merge
spec:
  backoffLimit: 1
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: edgegrasp:latest
          command: ["/bin/sh", "-c"]
          args:
            - exec edgegrasp merge --out /runs/merged /runs/shard_0 /runs/shard_1 /runs/shard_2 /runs/shard_3
          volumeMounts:
            - { name: runs, mountPath: /runs }
      volumes:
        - name: runs
          persistentVolumeClaim: { claimName: edgegrasp-runs }
