# An ingestion run (example): every mesh under /meshes (a volume the user provides, here the
# PVC srd-meshes) through the router in one IngestStream. srd ingest is resumable (stored ids are
# skipped), so a retried pod carries on where the last one stopped.
apiVersion: batch/v1
kind: Job
metadata:
  name: srd-ingest
spec:
  backoffLimit: 4
  template:
    metadata:
      labels:
        app.kubernetes.io/name: srd-ingest
    spec:
      restartPolicy: OnFailure
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
      containers:
        - name: srd-ingest
          image: srd
          command: ["/usr/local/bin/srd", "ingest", "/meshes", "--server", "srd-router:50050"]
          resources:
            requests:
              cpu: 100m
              memory: 128Mi
          volumeMounts:
            - name: meshes
              mountPath: /meshes
              readOnly: true
      volumes:
        - name: meshes
          persistentVolumeClaim:
            claimName: srd-meshes
            readOnly: true
