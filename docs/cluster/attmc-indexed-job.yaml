# attmc campaign as a Kubernetes Indexed Job: one shard per completion index (docs/cluster.md).
#   kubectl create configmap attmc-shard --from-file=docs/cluster/attmc-shard.sh
#   kubectl apply -f docs/cluster/attmc-indexed-job.yaml
# then, when the Job is complete, run `attmc merge /data/campaign/shard-* --out /data/campaign/merged`
# in a pod that mounts the same volume.
apiVersion: batch/v1
kind: Job
metadata:
  name: attmc-campaign
spec:
  completionMode: Indexed
  completions: 16          # = ATTMC_SHARDS
  parallelism: 4
  backoffLimitPerIndex: 3  # a failed index is retried; it resumes from its checkpoint
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: attmc
          image: registry.example.invalid/attmc:0.1.0   # an image with the attmc binary
          command: ["bash", "/opt/attmc/attmc-shard.sh"]
          env:
            - name: ATTMC_SHARDS
              value: "16"
            - name: ATTMC_RUNS
              value: "1000000"
            - name: ATTMC_OUT
              value: /data/campaign
            - name: ATTMC_ARGS
              value: "--scenario thesis-case1 --seed 7 --backend gpu --precision f64 --trace-runs= --quiet"
          # JOB_COMPLETION_INDEX is set by Kubernetes for Indexed Jobs.
          resources:
            limits:
              nvidia.com/gpu: 1
          volumeMounts:
            - { name: data, mountPath: /data }
            - { name: script, mountPath: /opt/attmc }
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: attmc-data       # ReadWriteMany, shared by every index
        - name: script
          configMap:
            name: attmc-shard
