# The fleet's map store: a 3-member etcd cluster that every planner replica shares
# ([planner.store] kind = "etcd" in planner.toml of this overlay). A map stored through any
# planner is written to etcd under /rumbo/maps/; every planner loads the maps at start and
# watches the prefix, so all replicas serve it within a second (deploy/README.md, "Fleet").
#
# Bootstrap: the three pods start together (podManagementPolicy: Parallel; a member is only
# ready once a quorum answers, so OrderedReady would wait forever for etcd-0) and find each
# other by their stable DNS names etcd-<i>.etcd.<namespace>.svc, which the headless Service
# etcd publishes before the pods are ready (publishNotReadyAddresses). --initial-cluster
# lists those names; it is only read on the first start: afterwards each member's data
# directory on its PersistentVolume holds the membership.
#
# To use a cluster's existing etcd instead, add the component ../../components/external-etcd
# (it deletes these objects and points the planners at your endpoints over TLS).
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: etcd
  labels:
    app.kubernetes.io/name: etcd
    app.kubernetes.io/component: map-store
spec:
  serviceName: etcd
  replicas: 3
  podManagementPolicy: Parallel
  updateStrategy:
    type: RollingUpdate
  selector:
    matchLabels:
      app.kubernetes.io/name: etcd
  template:
    metadata:
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "2381"
        prometheus.io/path: /metrics
      labels:
        app.kubernetes.io/name: etcd
        app.kubernetes.io/component: map-store
    spec:
      # etcd reads ETCD_* variables as flags; Service links would add ETCD_PORT and the like.
      enableServiceLinks: false
      automountServiceAccountToken: false
      terminationGracePeriodSeconds: 30
      # The image runs as root by default: run it as an unprivileged user; fsGroup makes the
      # volume writable for it.
      securityContext:
        runAsNonRoot: true
        runAsUser: 65532
        runAsGroup: 65532
        fsGroup: 65532
        fsGroupChangePolicy: OnRootMismatch
        seccompProfile:
          type: RuntimeDefault
      # One member per node where the cluster has the nodes (a lost node then costs one
      # member, not the quorum); still schedulable on a smaller cluster.
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: etcd
      containers:
        - name: etcd
          image: gcr.io/etcd-development/etcd:v3.5.17
          imagePullPolicy: IfNotPresent
          command: ["/usr/local/bin/etcd"]
          args:
            - --name=$(POD_NAME)
            # A directory etcd creates itself (mode 0700) on the volume.
            - --data-dir=/var/lib/etcd/data
            - --listen-client-urls=http://0.0.0.0:2379
            - --advertise-client-urls=http://$(POD_NAME).etcd.$(POD_NAMESPACE).svc:2379
            - --listen-peer-urls=http://0.0.0.0:2380
            - --initial-advertise-peer-urls=http://$(POD_NAME).etcd.$(POD_NAMESPACE).svc:2380
            - --initial-cluster=etcd-0=http://etcd-0.etcd.$(POD_NAMESPACE).svc:2380,etcd-1=http://etcd-1.etcd.$(POD_NAMESPACE).svc:2380,etcd-2=http://etcd-2.etcd.$(POD_NAMESPACE).svc:2380
            - --initial-cluster-state=new
            - --initial-cluster-token=rumbo-fleet-etcd
            # /metrics and /health in plain HTTP, apart from the client port (probes).
            - --listen-metrics-urls=http://0.0.0.0:2381
            # 512 MiB of maps at most, well inside the 1 GiB volume (the WAL and snapshots
            # need the rest); a full store answers puts with "database space exceeded".
            - --quota-backend-bytes=536870912
            # Keep one hour of history (the planners' watches resume from their revision).
            - --auto-compaction-mode=periodic
            - --auto-compaction-retention=1h
          env:
            - name: POD_NAME
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
            - name: POD_NAMESPACE
              valueFrom:
                fieldRef:
                  fieldPath: metadata.namespace
            # Go sizes its threads by the node's cores, not the CPU limit.
            - name: GOMAXPROCS
              valueFrom:
                resourceFieldRef:
                  containerName: etcd
                  resource: limits.cpu
          ports:
            - name: client
              containerPort: 2379
              protocol: TCP
            - name: peer
              containerPort: 2380
              protocol: TCP
            - name: metrics
              containerPort: 2381
              protocol: TCP
          # etcd's HTTP /health on the metrics port. Startup and liveness ask the member
          # itself (serializable=true: no leader needed, so a member is not restarted while
          # the cluster has no quorum; a full store is not a reason to restart either);
          # readiness asks for a linearizable read, i.e. a leader and a quorum.
          startupProbe:
            httpGet:
              path: /health?serializable=true&exclude=NOSPACE
              port: metrics
            periodSeconds: 5
            timeoutSeconds: 5
            failureThreshold: 60
          readinessProbe:
            httpGet:
              path: /health
              port: metrics
            periodSeconds: 5
            timeoutSeconds: 5
            failureThreshold: 3
          livenessProbe:
            httpGet:
              path: /health?serializable=true&exclude=NOSPACE
              port: metrics
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 6
          resources:
            requests:
              cpu: 100m
              memory: 128Mi
            limits:
              cpu: "1"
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
            - name: data
              mountPath: /var/lib/etcd
  # One PersistentVolumeClaim per member (data-etcd-0 .. data-etcd-2), from the cluster's
  # default StorageClass; kept when the StatefulSet is deleted or scaled down.
  volumeClaimTemplates:
    - metadata:
        name: data
        # part-of given here too: kustomize versions differ in labelling claim templates.
        labels:
          app.kubernetes.io/name: etcd
          app.kubernetes.io/component: map-store
          app.kubernetes.io/part-of: rumbo
      spec:
        accessModes: ["ReadWriteOnce"]
        resources:
          requests:
            storage: 1Gi
---
# Headless: one DNS name per member (etcd-0.etcd, etcd-1.etcd, etcd-2.etcd), published
# before the members are ready, which they need to find each other at bootstrap. The
# planners name the three members (planner.store.endpoints) and spread their requests over
# them.
apiVersion: v1
kind: Service
metadata:
  name: etcd
  labels:
    app.kubernetes.io/name: etcd
    app.kubernetes.io/component: map-store
spec:
  clusterIP: None
  publishNotReadyAddresses: true
  selector:
    app.kubernetes.io/name: etcd
  ports:
    - name: client
      port: 2379
      targetPort: client
      protocol: TCP
      appProtocol: grpc
    - name: peer
      port: 2380
      targetPort: peer
      protocol: TCP
---
# Two of three members keep the quorum: let only one go at a time.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: etcd
  labels:
    app.kubernetes.io/name: etcd
    app.kubernetes.io/component: map-store
spec:
  maxUnavailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: etcd
---
# This etcd has no authentication of its own (plaintext, inside the namespace): only the
# planners reach its client port, only the members its peer port. Enforced where the
# cluster's network plugin implements NetworkPolicy; the metrics port stays open (probes,
# Prometheus).
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: etcd
  labels:
    app.kubernetes.io/name: etcd
    app.kubernetes.io/component: map-store
spec:
  podSelector:
    matchLabels:
      app.kubernetes.io/name: etcd
  policyTypes: ["Ingress"]
  ingress:
    - from:
        - podSelector:
            matchLabels:
              app.kubernetes.io/name: rumbo-planner
        - podSelector:
            matchLabels:
              app.kubernetes.io/name: etcd
      ports:
        - port: 2379
          protocol: TCP
    - from:
        - podSelector:
            matchLabels:
              app.kubernetes.io/name: etcd
      ports:
        - port: 2380
          protocol: TCP
    - ports:
        - port: 2381
          protocol: TCP
