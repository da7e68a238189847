# Two replicas with less CPU and memory than the base's production sizing.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: neuroposed
spec:
  replicas: 2
  template:
    spec:
      containers:
        - name: neuroposed
          resources:
            requests:
              cpu: 250m
              memory: 64Mi
            limits:
              cpu: "2"
              memory: 192Mi
