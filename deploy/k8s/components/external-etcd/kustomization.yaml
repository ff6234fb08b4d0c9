# The fleet without its own etcd: the planners share the maps through an etcd that runs
# elsewhere (one your organisation operates), over TLS with a client certificate. Use it
# from an overlay of the fleet, deploy/k8s/overlays/<yours>/kustomization.yaml:
#
#   apiVersion: kustomize.config.k8s.io/v1beta1
#   kind: Kustomization
#   namespace: rumbo-fleet            # also for the Secret made here (name references)
#   resources: [../fleet]
#   components: [../../components/external-etcd]
#
# Before rendering: name your etcd's client URLs in planner.toml (endpoints, tls.domain) and
# put the CA, the planner's certificate and its key in tls/ (ca.pem, planner.pem,
# planner.key; kept out of git). deploy/README.md, "Fleet", has the etcd side (the user
# named by the certificate, its role on the prefix).
apiVersion: kustomize.config.k8s.io/v1alpha1
kind: Component

patches:
  # The overlay's own etcd (overlays/fleet/etcd.yaml) is not needed.
  - patch: |-
      $patch: delete
      apiVersion: apps/v1
      kind: StatefulSet
      metadata:
        name: etcd
  - patch: |-
      $patch: delete
      apiVersion: v1
      kind: Service
      metadata:
        name: etcd
  - patch: |-
      $patch: delete
      apiVersion: policy/v1
      kind: PodDisruptionBudget
      metadata:
        name: etcd
  - patch: |-
      $patch: delete
      apiVersion: networking.k8s.io/v1
      kind: NetworkPolicy
      metadata:
        name: etcd
  # The client certificate, read-only at /etc/rumbo/etcd-tls (planner.store.tls).
  - patch: |-
      apiVersion: apps/v1
      kind: Deployment
      metadata:
        name: rumbo-planner
      spec:
        template:
          spec:
            containers:
              - name: planner
                volumeMounts:
                  - name: etcd-tls
                    mountPath: /etc/rumbo/etcd-tls
                    readOnly: true
            volumes:
              - name: etcd-tls
                secret:
                  secretName: rumbo-planner-etcd-tls
                  defaultMode: 0440

# The fleet's planner settings with these endpoints and this TLS (planner.toml).
configMapGenerator:
  - name: rumbo-planner-config
    behavior: replace
    files: [planner.toml]

# From files kept out of git (tls/.gitignore); the name gets a content hash, so new
# certificates roll the planners.
secretGenerator:
  - name: rumbo-planner-etcd-tls
    type: Opaque
    files:
      - ca.pem=tls/ca.pem
      - planner.pem=tls/planner.pem
      - planner.key=tls/planner.key
