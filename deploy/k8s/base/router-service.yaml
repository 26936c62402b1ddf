# What clients use: srd --server srd-router:50050 (srd.v1.Srd, as one srd-server).
apiVersion: v1
kind: Service
metadata:
  name: srd-router
spec:
  selector:
    app.kubernetes.io/name: srd-router
  ports:
    - name: grpc
      port: 50050
      targetPort: grpc
