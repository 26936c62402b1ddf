# srd on Kubernetes (docs/deploy.md): srd-shard (a StatefulSet of srd-server, one RocksDB volume
# per pod, behind a headless Service) and srd-router (a Deployment and a Service) in front of it.
# Render with `kubectl kustomize deploy/k8s/base` or an overlay (overlays/dev: 1 shard,
# overlays/prod: 20). The shard count lives in two places that must agree, the StatefulSet's
# replicas and SHARD_COUNT of the srd-cluster ConfigMap (the router's --shard-count): an overlay
# changes both (tests/deploy/check_k8s.py checks it).
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
labels:
  - pairs:
      app.kubernetes.io/part-of: srd
resources:
  - shard-service.yaml
  - shard-statefulset.yaml
  - router-deployment.yaml
  - router-service.yaml
  - disruption-budgets.yaml
  - network-policies.yaml
  - ingest-job.yaml
configMapGenerator:
  - name: srd-cluster
    literals:
      - SHARD_COUNT=3
      # The StatefulSet's pod DNS names: <pod>.<headless service> (same namespace).
      - SHARD_TEMPLATE=srd-shard-{i}.srd-shard:50051
images:
  - name: srd
    newName: localhost/srd
    newTag: dev
