# Three replicas; the Secret mounted read-only where the config expects it.
# Probes stay the base's: grpc on the plaintext health endpoint (health_listen), which needs
# no TLS.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: neuroposed
spec:
  replicas: 3
  template:
    spec:
      containers:
        - name: neuroposed
          volumeMounts:
            - name: secrets
              mountPath: /etc/neuroposed/secrets
              readOnly: true
      volumes:
        - name: secrets
          secret:
            secretName: neuroposed-secrets
            # 0440: readable by the pod's fsGroup (65532), not by others.
            defaultMode: 288
