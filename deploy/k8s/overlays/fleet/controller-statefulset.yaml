# The controller of the fleet: a StatefulSet, so that its pods have stable names
# (rumbo-controller-0 .. rumbo-controller-3) and stable DNS names through the headless
# Service rumbo-controller-shards. Every replica can pilot every robot of the gateway; a
# robot is driven by at most one of them at a time because the gateway grants one lease
# per robot (another pilot gets FAILED_PRECONDITION naming the holder, the pod's name).
# Which replica drives which robot is the caller's choice: deploy/README.md, "Fleet".
# The pod template is the base Deployment's (scripts/validate-deploy.sh checks that they
# are the same after rendering).
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: rumbo-controller
  labels:
    app.kubernetes.io/name: rumbo-controller
    app.kubernetes.io/component: controller
spec:
  serviceName: rumbo-controller-shards
  replicas: 4
  # The pods do not depend on each other: start and replace them all at once.
  podManagementPolicy: Parallel
  updateStrategy:
    type: RollingUpdate
  selector:
    matchLabels:
      app.kubernetes.io/name: rumbo-controller
  template:
    metadata:
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
        prometheus.io/path: /metrics
      labels:
        app.kubernetes.io/name: rumbo-controller
        app.kubernetes.io/component: controller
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
        - name: controller
          image: rumbo:0.1.0
          imagePullPolicy: IfNotPresent
          command: ["/usr/local/bin/rumbo-controller"]
          args: ["--config", "/etc/rumbo/controller.toml"]
          env:
            - name: RUMBO_CONTROLLER_GATEWAY_TOKEN
              valueFrom:
                secretKeyRef:
                  name: rumbo-gateway-tokens
                  key: controller
            # The lease holder shown by the gateway (controller.holder): the pod's name.
            - name: RUMBO_CONTROLLER_HOLDER
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
          ports:
            - name: grpc
              containerPort: 50053
              protocol: TCP
            - name: metrics
              containerPort: 9464
              protocol: TCP
          # grpc.health.v1.Health on the service port: SERVING from the start, NOT_SERVING
          # once a SIGTERM starts the drain. Plaintext only: with [server] TLS on, replace
          # these by tcpSocket probes (the kubelet's gRPC probe does not speak TLS).
          startupProbe:
            grpc:
              port: 50053
            periodSeconds: 1
            failureThreshold: 30
          readinessProbe:
            grpc:
              port: 50053
            periodSeconds: 5
            timeoutSeconds: 1
            failureThreshold: 2
          livenessProbe:
            grpc:
              port: 50053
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
              mountPath: /etc/rumbo/controller.toml
              subPath: controller.toml
              readOnly: true
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: config
          configMap:
            name: rumbo-controller-config
        - name: tmp
          emptyDir:
            sizeLimit: 16Mi
