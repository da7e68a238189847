# Development: two small replicas, plaintext gRPC, no tokens (the base config as it is).
#   kubectl kustomize deploy/k8s/overlays/dev
# `bases` and `patchesStrategicMerge` are what kustomize v2.0.3 (kubectl 1.20) understands;
# kustomize v5 still accepts them and prints a deprecation warning for each.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization

bases:
  - ../../base

patchesStrategicMerge:
  - deployment-patch.yaml
