# rumbo-simulator: simulator: stands in for the robots.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: rumbo-simulator
  labels:
    app.kubernetes.io/name: rumbo-simulator
    app.kubernetes.io/component: simulator
spec:
  replicas: 1
  # One at a time: two gateways (or simulators) must never drive the same robots.
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: rumbo-simulator
  template:
    metadata:
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
        prometheus.io/path: /metrics
      labels:
        app.kubernetes.io/name: rumbo-simulator
        app.kubernetes.io/component: simulator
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
        - name: simulator
          image: rumbo:0.1.0
          imagePullPolicy: IfNotPresent
          command: ["/usr/local/bin/rumbo-simulator"]
          args: ["--config", "/etc/rumbo/simulator.toml"]
          ports:
            - name: grpc
              containerPort: 50055
              protocol: TCP
            - name: metrics
              containerPort: 9464
              protocol: TCP
          # grpc.health.v1.Health on the service port: SERVING from the start, NOT_SERVING
          # once a SIGTERM starts the drain. Plaintext only: with [server] TLS on, replace
          # these by tcpSocket probes (the kubelet's gRPC probe does not speak TLS).
          startupProbe:
            grpc:
              port: 50055
            periodSeconds: 1
            failureThreshold: 30
          readinessProbe:
            grpc:
              port: 50055
            periodSeconds: 5
            timeoutSeconds: 1
            failureThreshold: 2
          livenessProbe:
            grpc:
              port: 50055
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
              mountPath: /etc/rumbo/simulator.toml
              subPath: simulator.toml
              readOnly: true
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: config
          configMap:
            name: rumbo-simulator-config
        - name: tmp
          emptyDir:
            sizeLimit: 16Mi
---
apiVersion: v1
kind: Service
metadata:
  name: rumbo-simulator
  labels:
    app.kubernetes.io/name: rumbo-simulator
    app.kubernetes.io/component: simulator
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: rumbo-simulator
  ports:
    - name: grpc
      port: 50055
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc
