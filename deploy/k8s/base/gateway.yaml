# rumbo-gateway: robot gateway: the one door to every robot (leases, watchdog, tokens).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: rumbo-gateway
  labels:
    app.kubernetes.io/name: rumbo-gateway
    app.kubernetes.io/component: gateway
spec:
  replicas: 1
  # One at a time: two gateways (or simulators) must never drive the same robots.
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: rumbo-gateway
  template:
    metadata:
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
        prometheus.io/path: /metrics
      labels:
        app.kubernetes.io/name: rumbo-gateway
        app.kubernetes.io/component: gateway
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
        - name: gateway
          image: rumbo:0.1.0
          imagePullPolicy: IfNotPresent
          command: ["/usr/local/bin/rumbo-gateway"]
          args: ["--config", "/etc/rumbo/gateway.toml"]
          ports:
            - name: grpc
              containerPort: 50054
              protocol: TCP
            - name: metrics
              containerPort: 9464
              protocol: TCP
          # grpc.health.v1.Health on the service port: SERVING from the start, NOT_SERVING
          # once a SIGTERM starts the drain. Plaintext only: with [server] TLS on, replace
          # these by tcpSocket probes (the kubelet's gRPC probe does not speak TLS).
          startupProbe:
            grpc:
              port: 50054
            periodSeconds: 1
            failureThreshold: 30
          readinessProbe:
            grpc:
              port: 50054
            periodSeconds: 5
            timeoutSeconds: 1
            failureThreshold: 2
          livenessProbe:
            grpc:
              port: 50054
            periodSeconds: 10
            timeoutSeconds: 2
            failureThreshold: 3
          resources:
            requests:
              cpu: 100m
              memory: 64Mi
            limits:
              cpu: "1"
              memory: 256Mi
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
              mountPath: /etc/rumbo/gateway.toml
              subPath: gateway.toml
              readOnly: true
            - name: tmp
              mountPath: /tmp
            - name: tokens
              mountPath: /etc/rumbo/tokens
              readOnly: true
      volumes:
        - name: config
          configMap:
            name: rumbo-gateway-config
        - name: tmp
          emptyDir:
            sizeLimit: 16Mi
        - name: tokens
          secret:
            secretName: rumbo-gateway-tokens
            defaultMode: 0440
---
apiVersion: v1
kind: Service
metadata:
  name: rumbo-gateway
  labels:
    app.kubernetes.io/name: rumbo-gateway
    app.kubernetes.io/component: gateway
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: rumbo-gateway
  ports:
    - name: grpc
      port: 50054
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc
