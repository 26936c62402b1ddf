# 10M shapes (docs/deploy.md, the capacity plan): 20 shards of 500k shapes, each about 190 GB of
# memory (0.38 MB per shape measured) and 1 TB of store (1.94 MB per shape measured) on a 1.5 TiB
# volume; three routers.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ../../base
replicas:
  - name: srd-shard
    count: 20
  - name: srd-router
    count: 3
configMapGenerator:
  - name: srd-cluster
    behavior: merge
    literals:
      - SHARD_COUNT=20
images:
  - name: srd
    newName: registry.example.org/srd
    newTag: "0.1.0"
patches:
  - target:
      kind: StatefulSet
      name: srd-shard
    patch: |-
      - op: replace
        path: /spec/template/spec/containers/0/resources/requests/cpu
        value: "8"
      - op: replace
        path: /spec/template/spec/containers/0/resources/requests/memory
        value: 200Gi
      - op: replace
        path: /spec/template/spec/containers/0/resources/limits/memory
        value: 240Gi
      - op: replace
        path: /spec/volumeClaimTemplates/0/spec/resources/requests/storage
        value: 1536Gi
      - op: replace
        path: /spec/template/spec/containers/0/args
        value: ["--db", "/data/db", "--listen", "0.0.0.0:50051", "--workers", "6", "--max-k", "256", "--quiet"]
