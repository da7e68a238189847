# Voluntary disruptions (node drains, cluster upgrades) take down at most one replica at a time.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: neuroposed
  labels:
    app.kubernetes.io/name: neuroposed
    app.kubernetes.io/instance: neuroposed
    app.kubernetes.io/component: pose-server
    app.kubernetes.io/part-of: neuropose
    app.kubernetes.io/managed-by: kustomize
spec:
  maxUnavailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: neuroposed
      app.kubernetes.io/instance: neuroposed
