apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: rumbo-planner
spec:
  minAvailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: rumbo-planner
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: rumbo-trajectory
spec:
  minAvailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: rumbo-trajectory
---
# A controller pod evicted mid-Follow ends that Follow (the robot is stopped by the
# gateway's watchdog); let only one go at a time.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: rumbo-controller
spec:
  maxUnavailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: rumbo-controller
