# The shards answer only the routers (and the kubelet's probes, which most CNIs let through from
# the node); clients reach the routers on their gRPC port.
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: srd-shard
spec:
  podSelector:
    matchLabels:
      app.kubernetes.io/name: srd-shard
  policyTypes: ["Ingress"]
  ingress:
    - from:
        - podSelector:
            matchLabels:
              app.kubernetes.io/name: srd-router
      ports:
        - protocol: TCP
          port: grpc
---
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: srd-router
spec:
  podSelector:
    matchLabels:
      app.kubernetes.io/name: srd-router
  policyTypes: ["Ingress"]
  ingress:
    - ports:
        - protocol: TCP
          port: grpc
