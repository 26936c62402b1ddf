# One shard and one router, small requests and volume: a laptop or CI cluster.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ../../base
replicas:
  - name: srd-shard
    count: 1
  - name: srd-router
    count: 1
configMapGenerator:
  - name: srd-cluster
    behavior: merge
    literals:
      - SHARD_COUNT=1
patches:
  - target:
      kind: StatefulSet
      name: srd-shard
    patch: |-
      - op: replace
        path: /spec/template/spec/containers/0/resources/requests/cpu
        value: 500m
      - op: replace
        path: /spec/template/spec/containers/0/resources/requests/memory
        value: 512Mi
      - op: replace
        path: /spec/volumeClaimTemplates/0/spec/resources/requests/storage
        value: 2Gi
