apiVersion: v1
kind: Namespace
metadata:
  name: rumbo-fleet
  labels:
    # The pods already meet the "restricted" Pod Security Standard; enforce it.
    pod-security.kubernetes.io/enforce: restricted
    pod-security.kubernetes.io/enforce-version: latest
