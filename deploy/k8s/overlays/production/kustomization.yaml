# Production: three replicas, TLS on the gRPC port and bearer tokens, both from a Secret made of
# the (uncommitted) files in secrets/ -- see secrets/README.md.
#   kubectl kustomize deploy/k8s/overlays/production
# `bases` and `patchesStrategicMerge` are what kustomize v2.0.3 (kubectl 1.20) understands;
# kustomize v5 still accepts them and prints a deprecation warning for each.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization

bases:
  - ../../base

# The base config plus "tls" and "auth.tokens_file", pointing into the Secret's mount.
configMapGenerator:
  - name: neuroposed-config
    behavior: replace
    files:
      - neuroposed.json

# Certificate, key and tokens; a changed file changes the name's hash and so rolls the pods.
secretGenerator:
  - name: neuroposed-secrets
    type: Opaque
    files:
      - secrets/tls.crt
      - secrets/tls.key
      - secrets/tokens.json

# Labels for the generated ConfigMap/Secret (generatorOptions: kustomize v2.0.3 has no per-generator
# options).
generatorOptions:
  labels:
    app.kubernetes.io/name: neuroposed
    app.kubernetes.io/instance: neuroposed
    app.kubernetes.io/component: pose-server
    app.kubernetes.io/part-of: neuropose
    app.kubernetes.io/managed-by: kustomize

patchesStrategicMerge:
  - deployment-patch.yaml
