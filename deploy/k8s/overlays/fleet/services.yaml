# Headless Service: one DNS name per controller pod, for callers that pick a replica
# themselves: rumbo-controller-<k>.rumbo-controller-shards:50053 (k = 0..3, the
# StatefulSet's pods). The ClusterIP Service of the base (rumbo-controller) stays for
# callers that do not care which replica answers. The planners need no such Service: they
# share their maps through etcd (etcd.yaml), so any replica behind rumbo-planner serves
# every stored map.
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
