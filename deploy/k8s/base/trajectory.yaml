# rumbo-trajectory: navigator: trajectories along paths.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: rumbo-trajectory
  labels:
    app.kubernetes.io/name: rumbo-trajectory
    app.kubernetes.io/component: trajectory
spec:
  replicas: 1
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 0
      maxSurge: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: rumbo-trajectory
  template:
    metadata:
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
        prometheus.io/path: /metrics
      labels:
        app.kubernetes.io/name: rumbo-trajectory
        app.kubernetes.io/component: trajectory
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
        - name: trajectory
          image: rumbo:0.1.0
          imagePullPolicy: IfNotPresent
          command: ["/usr/local/bin/rumbo-trajectory"]
          args: ["--config", "/etc/rumbo/trajectory.toml"]
          ports:
            - name: grpc
              containerPort: 50052
              protocol: TCP
            - name: metrics
              containerPort: 9464
              protocol: TCP
          # grpc.health.v1.Health on the service port: SERVING from the start, NOT_SERVING
          # once a SIGTERM starts the drain. Plaintext only: with [server] TLS on, replace
          # these by tcpSocket probes (the kubelet's gRPC probe does not speak TLS).
          startupProbe:
            grpc:
              port: 50052
            periodSeconds: 1
            failureThreshold: 30
          readinessProbe:
            grpc:
              port: 50052
            periodSeconds: 5
            timeoutSeconds: 1
            failureThreshold: 2
          livenessProbe:
            grpc:
              port: 50052
            periodSeconds: 10
            timeoutSeconds: 2
            failureThreshold: 3
          resources:
            requests:
              cpu: 250m
              memory: 128Mi
            limits:
              cpu: "2"
              memory: 512Mi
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
              mountPath: /etc/rumbo/trajectory.toml
              subPath: trajectory.toml
              readOnly: true
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: config
          configMap:
            name: rumbo-trajectory-config
        - name: tmp
          emptyDir:
            sizeLimit: 16Mi
---
apiVersion: v1
kind: Service
metadata:
  name: rumbo-trajectory
  labels:
    app.kubernetes.io/name: rumbo-trajectory
    app.kubernetes.io/component: trajectory
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: rumbo-trajectory
  ports:
    - name: grpc
      port: 50052
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc
