# neuroposed on Kubernetes: the objects every environment shares. Render with
#   kubectl kustomize deploy/k8s/base
# Written in the syntax both kustomize v2.0.3 (kubectl 1.20) and v5 accept without warnings:
# resources are files, labels are spelled out in each object (no commonLabels/labels).
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization

resources:
  - deployment.yaml
  - service.yaml
  - service-headless.yaml
  - poddisruptionbudget.yaml

# The daemon's config; the name gets a hash of the content, so a changed config rolls the pods.
configMapGenerator:
  - name: neuroposed-config
    files:
      - neuroposed.json

# Labels for the generated ConfigMap/Secret (generatorOptions: kustomize v2.0.3 has no per-generator
# options).
generatorOptions:
  labels:
    app.kubernetes.io/name: neuroposed
    app.kubernetes.io/instance: neuroposed
    app.kubernetes.io/component: pose-server
    app.kubernetes.io/part-of: neuropose
    app.kubernetes.io/managed-by: kustomize
