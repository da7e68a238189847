# The regular ClusterIP Service: one virtual IP, balanced per TCP connection by kube-proxy. A gRPC
# client keeps one HTTP/2 connection, so all its calls land on one replica; use it behind a
# gRPC-aware proxy (ingress, mesh) that balances per call, or for simple tools.
apiVersion: v1
kind: Service
metadata:
  name: neuroposed
  labels:
    app.kubernetes.io/name: neuroposed
    app.kubernetes.io/instance: neuroposed
    app.kubernetes.io/component: pose-server
    app.kubernetes.io/part-of: neuropose
    app.kubernetes.io/managed-by: kustomize
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: neuroposed
    app.kubernetes.io/instance: neuroposed
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc
