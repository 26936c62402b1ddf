# Six shards of about 1.7M shapes each for 10M shapes (docs/deploy.md, the capacity plan), three
# routers, the requests and volumes of that plan.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ../../base
replicas:
  - name: srd-shard
    count: 6
  - name: srd-router
    count: 3
configMapGenerator:
  - name: srd-cluster
    behavior: merge
    literals:
      - SHARD_COUNT=6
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
        value: 96Gi
      - op: replace
        path: /spec/template/spec/containers/0/resources/limits/memory
        value: 112Gi
      - op: replace
        path: /spec/volumeClaimTemplates/0/spec/resources/requests/storage
        value: 3Ti
      - op: replace
        path: /spec/template/spec/containers/0/args
        value: ["--db", "/data/db", "--listen", "0.0.0.0:50051", "--workers", "6", "--max-k", "256", "--quiet"]
