# A voluntary disruption (a node drain) takes at most one shard at a time (its shapes are then
# missing from answers, flagged partial) and keeps a router.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: srd-shard
spec:
  maxUnavailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: srd-shard
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: srd-router
spec:
  minAvailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: srd-router
