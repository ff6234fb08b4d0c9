# Planner and trajectory are stateless per request (the planners' stored maps live in the
# shared etcd, etcd.yaml; a new planner pod loads them at start): scale them on CPU.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: rumbo-planner
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: rumbo-planner
  minReplicas: 2
  maxReplicas: 8
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300
---
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: rumbo-trajectory
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: rumbo-trajectory
  minReplicas: 2
  maxReplicas: 8
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300
