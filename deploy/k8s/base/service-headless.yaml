# The headless Service: no virtual IP; DNS answers with the address of every ready pod, so a gRPC
# client with the round_robin policy and the target
#   dns:///neuroposed-headless.NAMESPACE.svc:50051
# opens a connection to each replica and spreads its calls over them. A draining pod leaves the
# answer as soon as it is not ready.
apiVersion: v1
kind: Service
metadata:
  name: neuroposed-headless
  labels:
    app.kubernetes.io/name: neuroposed
    app.kubernetes.io/instance: neuroposed
    app.kubernetes.io/component: pose-server
    app.kubernetes.io/part-of: neuropose
    app.kubernetes.io/managed-by: kustomize
spec:
  clusterIP: None
  publishNotReadyAddresses: false
  selector:
    app.kubernetes.io/name: neuroposed
    app.kubernetes.io/instance: neuroposed
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc
