# Headless Services: one DNS name per pod, for callers that pick a replica themselves.
#   rumbo-controller-<k>.rumbo-controller-shards:50053  (k = 0..3, the StatefulSet's pods)
#   rumbo-planner-pods resolves to every planner pod's address (to store a map on each).
# The ClusterIP Services of the base (rumbo-controller, rumbo-planner) stay for callers
# that do not care which replica answers.
apiVersion: v1
kind: Service
metadata:
  name: rumbo-controller-shards
  labels:
    app.kubernetes.io/name: rumbo-controller
    app.kubernetes.io/component: controller
spec:
  clusterIP: None
  publishNotReadyAddresses: false
  selector:
    app.kubernetes.io/name: rumbo-controller
  ports:
    - name: grpc
      port: 50053
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc
---
apiVersion: v1
kind: Service
metadata:
  name: rumbo-planner-pods
  labels:
    app.kubernetes.io/name: rumbo-planner
    app.kubernetes.io/component: planner
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: rumbo-planner
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc
