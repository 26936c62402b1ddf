# Headless: it gives each shard pod a stable DNS name (srd-shard-0.srd-shard, ...), which the
# router hashes; not-ready pods are published too, so the router reaches a shard as soon as it
# listens (its health, not DNS, decides whether answers are whole).
apiVersion: v1
kind: Service
metadata:
  name: srd-shard
spec:
  clusterIP: None
  publishNotReadyAddresses: true
  selector:
    app.kubernetes.io/name: srd-shard
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
