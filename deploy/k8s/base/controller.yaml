# rumbo-controller: pilot: the 10 Hz control loop (Follow).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: rumbo-controller
  labels:
    app.kubernetes.io/name: rumbo-controller
    app.kubernetes.io/component: controller
spec:
  replicas: 1
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 0
      maxSurge: 1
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
---
apiVersion: v1
kind: Service
metadata:
  name: rumbo-controller
  labels:
    app.kubernetes.io/name: rumbo-controller
    app.kubernetes.io/component: controller
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: rumbo-controller
  ports:
    - name: grpc
      port: 50053
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc
