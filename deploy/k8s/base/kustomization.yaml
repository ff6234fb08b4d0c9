# The rumbo stack: one Deployment and one Service per service, configuration in
# ConfigMaps (the TOML file each binary reads with --config), the gateway's bearer tokens
# in a Secret. Render an overlay, not this base: `kubectl kustomize deploy/k8s/overlays/lab`.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization

labels:
  - pairs:
      app.kubernetes.io/part-of: rumbo
    includeSelectors: false
    includeTemplates: true

resources:
  - planner.yaml
  - trajectory.yaml
  - controller.yaml
  - gateway.yaml
  - simulator.yaml

# The names get a content hash, so a configuration change rolls the pods.
configMapGenerator:
  - name: rumbo-planner-config
    files: [config/planner.toml]
  - name: rumbo-trajectory-config
    files: [config/trajectory.toml]
  - name: rumbo-controller-config
    files: [config/controller.toml]
  - name: rumbo-gateway-config
    files: [config/gateway.toml]
  - name: rumbo-simulator-config
    files: [config/simulator.toml]

# The gateway reads each token from a file of this Secret (gateway.tokens[].token_file);
# planner and controller get theirs as RUMBO_<SERVICE>_GATEWAY_TOKEN. THESE VALUES ARE
# PLACEHOLDERS: replace them (overlay secretGenerator with behavior: replace, or a Secret
# made outside git) before the cluster is reachable by anyone else. A token is at least 8
# printable characters without spaces or a newline.
secretGenerator:
  - name: rumbo-gateway-tokens
    type: Opaque
    literals:
      - planner=replace-me-planner-observer-token
      - controller=replace-me-controller-pilot-token

images:
  - name: rumbo
    newTag: 0.1.0
