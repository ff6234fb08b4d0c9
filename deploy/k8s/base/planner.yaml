# rumbo-planner: mission planner: maps, visibility graph, shortest paths, Navigate.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: rumbo-planner
  labels:
    app.kubernetes.io/name: rumbo-planner
    app.kubernetes.io/component: planner
spec:
  replicas: 1
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 0
      maxSurge: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: rumbo-planner
  template:
    metadata:
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
        prometheus.io/path: /metrics
      labels:
        app.kubernetes.io/name: rumbo-planner
        app.kubernetes.io/component: planner
    spec:
      # Kubernetes would otherwise inject RUMBO_<SERVICE>_PORT, RUMBO_<SERVICE>_SERVICE_HOST...
      # for every Service named rumbo-<service>; the services read RUMBO_<SERVICE>_* as
      # settings and refuse unknown ones (exit 64).
      enableServiceLinks: false
      automountServiceAccountToken: false
      terminationGracePeriodSeconds: 10
      securityContext:
        runAsNonRoot: true
        runAsUser: 65532
        runAsGroup: 65532
        fsGroup: 65532
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: planner
          image: rumbo:0.1.0
          imagePullPolicy: IfNotPresent
          command: ["/usr/local/bin/rumbo-planner"]
          args: ["--config", "/etc/rumbo/planner.toml"]
          env:
            - name: RUMBO_PLANNER_GATEWAY_TOKEN
              valueFrom:
                secretKeyRef:
                  name: rumbo-gateway-tokens
                  key: planner
          ports:
            - name: grpc
              containerPort: 50051
              protocol: TCP
            - name: metrics
              containerPort: 9464
              protocol: TCP
          # grpc.health.v1.Health on the service port: SERVING from the start, NOT_SERVING
          # once a SIGTERM starts the drain. Plaintext only: with [server] TLS on, replace
          # these by tcpSocket probes (the kubelet's gRPC probe does not speak TLS).
          startupProbe:
            grpc:
              port: 50051
            periodSeconds: 1
            failureThreshold: 30
          readinessProbe:
            grpc:
              port: 50051
            periodSeconds: 5
            timeoutSeconds: 1
            failureThreshold: 2
          livenessProbe:
            grpc:
              port: 50051
            periodSeconds: 10
            timeoutSeconds: 2
            failureThreshold: 3
          resources:
            requests:
              cpu: 250m
              memory: 128Mi
            limits:
              cpu: "2"
              memory: 1Gi
          securityContext:
            runAsNonRoot: true
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            privileged: false
            capabilities:
              drop: ["ALL"]
            seccompProfile:
              type: RuntimeDefault
          volumeMounts:
            - name: config
              mountPath: /etc/rumbo/planner.toml
              subPath: planner.toml
              readOnly: true
            - name: tmp
              mountPath: /tmp
            - name: maps
              mountPath: /var/lib/rumbo/maps
      volumes:
        - name: config
          configMap:
            name: rumbo-planner-config
        - name: tmp
          emptyDir:
            sizeLimit: 16Mi
        # The map store (planner.data_dir). An emptyDir lives as long as the pod: maps
        # survive a container restart, not a rescheduling (see deploy/README.md).
        - name: maps
          emptyDir:
            sizeLimit: 1Gi
---
apiVersion: v1
kind: Service
metadata:
  name: rumbo-planner
  labels:
    app.kubernetes.io/name: rumbo-planner
    app.kubernetes.io/component: planner
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: rumbo-planner
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc
