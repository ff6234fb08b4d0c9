# A lab: one replica of each service in the namespace rumbo-lab, one simulated robot
# (amigo-1). Render: kubectl kustomize deploy/k8s/overlays/lab
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization

namespace: rumbo-lab

# The base labels its own objects; this labels the overlay's too.
labels:
  - pairs:
      app.kubernetes.io/part-of: rumbo
    includeSelectors: false
    includeTemplates: true

resources:
  - namespace.yaml
  - ../../base

replicas:
  - name: rumbo-planner
    count: 1
  - name: rumbo-trajectory
    count: 1
  - name: rumbo-controller
    count: 1
  - name: rumbo-gateway
    count: 1
  - name: rumbo-simulator
    count: 1
