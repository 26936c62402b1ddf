# `kubectl kustomize deploy/k8s` renders the base (3 shards); overlays/dev and overlays/prod
# render the 1-shard and 20-shard clusters.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - base
