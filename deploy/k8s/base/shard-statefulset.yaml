# The shards: srd-server with its RocksDB store on a volume of its own (volumeClaimTemplates).
# A pod keeps its name, and so its shapes, across restarts: the router places ids by the names.
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: srd-shard
spec:
  serviceName: srd-shard
  replicas: 3
  podManagementPolicy: Parallel   # shards are independent: start and stop them together
  selector:
    matchLabels:
      app.kubernetes.io/name: srd-shard
  template:
    metadata:
      labels:
        app.kubernetes.io/name: srd-shard
    spec:
      # srd-server drains on SIGTERM: running calls get 5 s (ServerOptions::shutdown_grace), queued
      # feature computations finish (at most --max-in-flight 8 of about 0.1-1 s each on 2 workers),
      # then RocksDB closes. 30 s covers both with room; SIGKILL after it loses nothing
      # acknowledged (every Ingest is a synced batch), only the unanswered calls.
      terminationGracePeriodSeconds: 30
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      containers:
        - name: srd-server
          image: srd
          args: ["--db", "/data/db", "--listen", "0.0.0.0:50051", "--workers", "2", "--max-k", "256", "--quiet"]
          ports:
            - name: grpc
              containerPort: 50051
          # Kubernetes' own gRPC probe speaks grpc.health.v1, which srd-server serves.
          readinessProbe:
            grpc:
              port: 50051
            periodSeconds: 5
            failureThreshold: 2
          livenessProbe:
            grpc:
              port: 50051
            initialDelaySeconds: 10
            periodSeconds: 10
            failureThreshold: 3
          # Opening a large store loads every shape's features into memory before it listens.
          startupProbe:
            grpc:
              port: 50051
            periodSeconds: 5
            failureThreshold: 60
          resources:
            requests:
              cpu: "2"
              memory: 2Gi
            limits:
              memory: 4Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: data
              mountPath: /data
  volumeClaimTemplates:
    - metadata:
        name: data
      spec:
        accessModes: ["ReadWriteOnce"]
        resources:
          requests:
            storage: 20Gi
