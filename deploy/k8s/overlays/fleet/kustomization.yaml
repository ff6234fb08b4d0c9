# A fleet: planner and trajectory scaled by HorizontalPodAutoscalers (CPU), the planners
# sharing their maps through a 3-member etcd (etcd.yaml, planner.toml), four controller
# replicas in a StatefulSet with stable names, one gateway (it holds the leases and the
# watchdogs of its robots) and one simulator with eight robots.
# How robots are assigned to controllers: deploy/README.md, "Fleet".
# Render: kubectl kustomize deploy/k8s/overlays/fleet
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization

namespace: rumbo-fleet

# The base labels its own objects; this labels the overlay's too.
labels:
  - pairs:
      app.kubernetes.io/part-of: rumbo
    includeSelectors: false
    includeTemplates: true

resources:
  - namespace.yaml
  - ../../base
  - hpa.yaml
  - controller-statefulset.yaml
  - services.yaml
  - pdb.yaml
  - etcd.yaml

patches:
  # The controller runs as the StatefulSet of controller-statefulset.yaml instead.
  - target:
      group: apps
      version: v1
      kind: Deployment
      name: rumbo-controller
    patch: |-
      $patch: delete
      apiVersion: apps/v1
      kind: Deployment
      metadata:
        name: rumbo-controller
  # The autoscalers own the replica counts: start at their minimum.
  - target:
      kind: Deployment
      name: rumbo-(planner|trajectory)
    patch: |-
      - op: replace
        path: /spec/replicas
        value: 2

configMapGenerator:
  - name: rumbo-gateway-config
    behavior: replace
    files: [gateway.toml]
  # The base's planner settings plus [planner.store] kind = "etcd".
  - name: rumbo-planner-config
    behavior: replace
    files: [planner.toml]
