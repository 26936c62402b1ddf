# srd-router: stateless, so a Deployment; its shards are the StatefulSet's pods by DNS name
# (--shard-template with --shard-count from the srd-cluster ConfigMap).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: srd-router
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: srd-router
  template:
    metadata:
      labels:
        app.kubernetes.io/name: srd-router
    spec:
      terminationGracePeriodSeconds: 15   # the router drains in 5 s (RouterOptions::shutdown_grace)
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
      containers:
        - name: srd-router
          image: srd
          command: ["/usr/local/bin/srd-router"]
          args: ["--shard-template", "$(SHARD_TEMPLATE)", "--shard-count", "$(SHARD_COUNT)",
                 "--listen", "0.0.0.0:50050", "--quiet"]
          envFrom:
            - configMapRef:
                name: srd-cluster
          ports:
            - name: grpc
              containerPort: 50050
          # Ready only while every shard is SERVING (the router's health follows its shards);
          # alive while it listens, so a down shard never restarts the routers.
          readinessProbe:
            grpc:
              port: 50050
            periodSeconds: 5
          livenessProbe:
            tcpSocket:
              port: grpc
            periodSeconds: 10
          resources:
            requests:
              cpu: 500m
              memory: 256Mi
            limits:
              memory: 1Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
