#!/usr/bin/env python3
"""Checks the rendered rumbo manifests (called by scripts/validate-deploy.sh).

For each rendered overlay (a multi-document YAML file from `kustomize build`):

* every object against the Kubernetes OpenAPI schemas of each `--k8s-version`, strictly
  (unknown fields are errors; so is a kind/apiVersion that has no schema there);
* the rules the schemas cannot express: non-root read-only containers, requests and
  limits, `enableServiceLinks: false`, every ConfigMap, Secret, key, volume (or volume
  claim template) and port that is referred to exists, Services select pods and name their
  ports, the autoscalers, disruption budgets and network policies match workloads. rumbo's
  own pods (named rumbo-<service> or running the rumbo image) are probed by gRPC on their
  port, for the server as a whole; another program (the fleet's etcd) by one probe of its
  own kind (grpc, httpGet or tcpSocket) on one of its container ports;
* an etcd StatefulSet: an odd number (3+) of members started in parallel, each named
  after its pod, `--initial-cluster` listing every pod by its stable DNS name behind a
  headless Service that publishes not-ready addresses, the data directory on the member's
  volume with a quota below its size, and a disruption budget that keeps the quorum;
* the TOML file of every ConfigMap: only the tables the service accepts, the listen port
  is the container's port, every client address names a Service of the render on the
  port that Service serves (a StatefulSet pod's name: a pod it has), every gateway token
  file is a key of a mounted Secret, every token is a valid bearer token; the planner's
  map store (`[planner.store]`): files, or etcd at endpoints of the render, or outside it
  over https:// with a client certificate from a mounted Secret;
* per overlay: the lab keeps the maps in files and runs no etcd; the fleet (and the fleet
  with a component, labelled `fleet+<component>`) shares them through etcd, with the
  base's planner settings otherwise;
* with `--bin-dir` (the built binaries), each service started with its rendered
  configuration and the environment the manifest gives it: it must accept it (print
  `listening on`) and drain on SIGTERM (exit 0). Peers and etcd are not reached (closed
  loopback port; the planner starts degraded), files from Secrets are copied to a
  temporary directory.

The compose file (`--compose`, the output of `docker-compose config`) gets the same
configuration, address and binary checks. Prints what it checked; exits 1 on any error.
"""

from __future__ import annotations

import argparse
import base64
import os
import re
import select
import signal
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import yaml

SERVICES = {
    "planner": 50051,
    "trajectory": 50052,
    "controller": 50053,
    "gateway": 50054,
    "simulator": 50055,
}
WORKLOADS = ("Deployment", "StatefulSet")
TOKEN_RE = re.compile(r"^[!-~]{8,}$")  # the gateway: 8+ characters, no space or control character


class Checker:
    def __init__(self) -> None:
        self.errors: list[str] = []
        self.checked: list[str] = []

    def error(self, where: str, message: str) -> None:
        self.errors.append(f"{where}: {message}")

    def ok(self, what: str) -> None:
        self.checked.append(what)


def load_docs(path: Path) -> list[dict]:
    with path.open() as f:
        return [d for d in yaml.safe_load_all(f) if d]


def index(docs: list[dict]) -> dict[tuple[str, str], dict]:
    return {(d["kind"], d["metadata"]["name"]): d for d in docs}


def kn(doc: dict) -> str:
    return f"{doc['kind']}/{doc['metadata']['name']}"


# --- schemas -------------------------------------------------------------------------


def check_schemas(c: Checker, label: str, docs: list[dict], versions: list[str]) -> None:
    import kubernetes_validate as kv
    from kubernetes_validate.utils import SchemaNotFoundError

    for version in versions:
        for doc in docs:
            where = f"{label}: {kn(doc)} (Kubernetes {version})"
            try:
                kv.validate(doc, version, strict=True)
            except kv.ValidationError as e:
                path = ".".join(str(p) for p in e.path)
                c.error(where, f"schema: {path}: {e.message}")
            except SchemaNotFoundError:
                c.error(where, f"no schema for {doc.get('apiVersion')} {doc['kind']}")
        c.ok(f"{label}: {len(docs)} objects valid against the Kubernetes {version} schemas (strict)")


# --- workloads -------------------------------------------------------------------------


def component(doc: dict) -> str | None:
    name = doc["metadata"]["name"]
    svc = name.removeprefix("rumbo-")
    return svc if svc in SERVICES else None


def image_name(image: str) -> str:
    """`rumbo` for `rumbo:0.1.0` or `registry/x/rumbo@sha256:...`."""
    return image.split("@")[0].rsplit("/", 1)[-1].split(":")[0]


def is_rumbo(doc: dict) -> bool:
    """One of rumbo's own workloads (by name or by image): these get the strict rules."""
    containers = doc["spec"]["template"]["spec"].get("containers", [])
    return component(doc) is not None or any(image_name(ct.get("image", "")) == "rumbo" for ct in containers)


def claim_templates(doc: dict) -> dict[str, dict]:
    """A StatefulSet's volumeClaimTemplates by name (each pod's PersistentVolumeClaim)."""
    return {t["metadata"]["name"]: t for t in doc["spec"].get("volumeClaimTemplates", [])}


def quantity(text: str) -> float:
    """A Kubernetes quantity (1Gi, 512Mi, 500M, 2) in its base unit."""
    m = re.fullmatch(r"([0-9.]+)([KMGTPE]i?|m)?", str(text))
    if not m:
        raise ValueError(f"not a quantity: {text!r}")
    units = {"": 1, "m": 1e-3}
    for i, u in enumerate("KMGTPE", 1):
        units[u] = 1000**i
        units[u + "i"] = 1024**i
    return float(m.group(1)) * units[m.group(2) or ""]


def check_workload(c: Checker, label: str, doc: dict, objects: dict) -> None:
    where = f"{label}: {kn(doc)}"
    spec = doc["spec"]
    pod = spec["template"]["spec"]
    labels = spec["template"]["metadata"].get("labels", {})
    selector = spec["selector"].get("matchLabels", {})
    if not selector or any(labels.get(k) != v for k, v in selector.items()):
        c.error(where, f"selector {selector} does not match the template labels {labels}")
    if pod.get("enableServiceLinks") is not False:
        c.error(
            where,
            "enableServiceLinks must be false: Kubernetes would set RUMBO_<SERVICE>_PORT "
            "etc., which the service reads as unknown settings (exit 64)",
        )
    psc = pod.get("securityContext", {})
    if psc.get("seccompProfile", {}).get("type") != "RuntimeDefault":
        c.error(where, "pod securityContext.seccompProfile.type must be RuntimeDefault")
    volumes = {v["name"]: v for v in pod.get("volumes", [])}
    claims = claim_templates(doc)
    for name, t in claims.items():
        if name in volumes:
            c.error(where, f"volumeClaimTemplate {name} has the name of a volume")
        if "storage" not in t["spec"].get("resources", {}).get("requests", {}):
            c.error(where, f"volumeClaimTemplate {name}: resources.requests.storage missing")
        if not t["spec"].get("accessModes"):
            c.error(where, f"volumeClaimTemplate {name}: accessModes missing")
    rumbo = is_rumbo(doc)
    for v in volumes.values():
        if "configMap" in v and ("ConfigMap", v["configMap"]["name"]) not in objects:
            c.error(where, f"volume {v['name']}: no ConfigMap {v['configMap']['name']}")
        if "secret" in v and ("Secret", v["secret"]["secretName"]) not in objects:
            c.error(where, f"volume {v['name']}: no Secret {v['secret']['secretName']}")
    if not pod.get("containers"):
        c.error(where, "no containers")
    for ct in pod.get("containers", []):
        cw = f"{where} container {ct['name']}"
        sc = ct.get("securityContext", {})
        if not (sc.get("runAsNonRoot") or psc.get("runAsNonRoot")):
            c.error(cw, "runAsNonRoot must be true")
        if (sc.get("runAsUser", psc.get("runAsUser")) or 0) == 0:
            c.error(cw, "runAsUser must be set and not 0")
        if sc.get("readOnlyRootFilesystem") is not True:
            c.error(cw, "readOnlyRootFilesystem must be true")
        if sc.get("allowPrivilegeEscalation") is not False:
            c.error(cw, "allowPrivilegeEscalation must be false")
        if "ALL" not in sc.get("capabilities", {}).get("drop", []):
            c.error(cw, "capabilities.drop must contain ALL")
        if sc.get("capabilities", {}).get("add"):
            c.error(cw, "adds capabilities")
        res = ct.get("resources", {})
        for kind in ("requests", "limits"):
            for r in ("cpu", "memory"):
                if r not in res.get(kind, {}):
                    c.error(cw, f"resources.{kind}.{r} missing")
        ports = {p["containerPort"] for p in ct.get("ports", [])}
        port_names = {p["name"]: p["containerPort"] for p in ct.get("ports", []) if "name" in p}
        for probe in ("startupProbe", "livenessProbe", "readinessProbe"):
            p = ct.get(probe)
            if not p and probe == "startupProbe":
                continue
            if rumbo:
                # rumbo's services: grpc.health.v1.Health of the server as a whole.
                if not p or "grpc" not in p:
                    c.error(cw, f"{probe} must be a grpc probe")
                elif p["grpc"]["port"] not in ports:
                    c.error(cw, f"{probe} port {p['grpc']['port']} is not a container port {sorted(ports)}")
                elif p["grpc"].get("service", "") != "":
                    c.error(cw, f"{probe} should check the server as a whole (service \"\")")
                continue
            # Another program (etcd): its own health check, over the network, on its port.
            kinds = [k for k in ("grpc", "httpGet", "tcpSocket") if p and k in p]
            if len(kinds) != 1:
                c.error(cw, f"{probe} must be one grpc, httpGet or tcpSocket probe")
                continue
            port = p[kinds[0]]["port"]
            if port not in ports and port not in port_names:
                c.error(cw, f"{probe} port {port!r} is not a container port {sorted(ports)} or its name")
        for m in ct.get("volumeMounts", []):
            if m["name"] not in volumes and m["name"] not in claims:
                c.error(cw, f"volumeMount {m['name']}: no such volume or volumeClaimTemplate")
            elif "subPath" in m and "configMap" in volumes.get(m["name"], {}):
                cm = objects.get(("ConfigMap", volumes[m["name"]]["configMap"]["name"]))
                if cm and m["subPath"] not in cm.get("data", {}):
                    c.error(cw, f"volumeMount {m['name']}: ConfigMap has no key {m['subPath']}")
        for e in ct.get("env", []):
            ref = e.get("valueFrom", {}).get("secretKeyRef")
            if ref:
                sec = objects.get(("Secret", ref["name"]))
                if not sec:
                    c.error(cw, f"env {e['name']}: no Secret {ref['name']}")
                elif ref["key"] not in sec.get("data", {}):
                    c.error(cw, f"env {e['name']}: Secret {ref['name']} has no key {ref['key']}")
            ref = e.get("valueFrom", {}).get("configMapKeyRef")
            if ref:
                cm = objects.get(("ConfigMap", ref["name"]))
                if not cm or ref["key"] not in cm.get("data", {}):
                    c.error(cw, f"env {e['name']}: no ConfigMap key {ref['name']}/{ref['key']}")
        svc = component(doc)
        if svc:
            prefix = f"RUMBO_{svc.upper()}_"
            for e in ct.get("env", []):
                if e["name"].startswith("RUMBO_") and not e["name"].startswith(prefix):
                    c.error(cw, f"env {e['name']}: not a {prefix}* setting of this service")
    probes = "gRPC probes" if rumbo else "its own probes"
    c.ok(f"{label}: {kn(doc)}: non-root, read-only, no capabilities, {probes}, resources, references")


def selected(workloads: list[dict], labels: dict) -> list[dict]:
    """The workloads whose pod template carries every label of a matchLabels selector."""
    return [
        w for w in workloads
        if labels and all(w["spec"]["template"]["metadata"].get("labels", {}).get(k) == v for k, v in labels.items())
    ]


# --- etcd (the fleet's map store) -------------------------------------------------------


def runs_etcd(w: dict) -> bool:
    return any(
        image_name(ct.get("image", "")) == "etcd" or (ct.get("command") or [""])[0].endswith("/etcd")
        for ct in w["spec"]["template"]["spec"].get("containers", [])
    )


def etcd_flags(ct: dict) -> dict[str, str]:
    flags = {}
    for a in (ct.get("command") or [])[1:] + (ct.get("args") or []):
        m = re.fullmatch(r"--([a-z0-9-]+)(?:=(.*))?", a)
        if m:
            flags[m.group(1)] = m.group(2) if m.group(2) is not None else "true"
    return flags


def check_etcd(c: Checker, label: str, w: dict, objects: dict, namespace: str | None, resolve) -> None:
    """An etcd cluster run by the render: a StatefulSet of an odd number (3+) of members
    started together, each named after its pod, the initial cluster listing every pod by its
    stable DNS name (published before the pods are ready), the data on each member's
    volume within its size, and a disruption budget that keeps the quorum."""
    where = f"{label}: {kn(w)} (etcd)"
    if w["kind"] != "StatefulSet":
        c.error(where, "etcd runs as a StatefulSet (stable member names, a volume per member)")
        return
    spec = w["spec"]
    name, n, svc = w["metadata"]["name"], spec.get("replicas", 1), spec.get("serviceName", "")
    members = [f"{name}-{i}" for i in range(n)]
    if n < 3 or n % 2 == 0:
        c.error(where, f"replicas {n}: an odd number of members, 3 or more (the quorum survives the loss of one)")
    if spec.get("podManagementPolicy") != "Parallel":
        c.error(where, "podManagementPolicy must be Parallel: a member is ready only once a quorum answers, "
                "so OrderedReady would wait for the first member forever")
    hs = objects.get(("Service", svc))
    if hs and hs["spec"].get("publishNotReadyAddresses") is not True:
        c.error(where, f"the headless Service {svc} must set publishNotReadyAddresses: true "
                "(the members find each other by DNS before any of them is ready)")
    ct = next(x for x in spec["template"]["spec"]["containers"] if runs_etcd({"spec": {"template": {"spec": {"containers": [x]}}}}))
    f = etcd_flags(ct)
    fields = {
        e["name"]: e["valueFrom"]["fieldRef"]["fieldPath"]
        for e in ct.get("env", []) if "fieldRef" in e.get("valueFrom", {})
    }
    pod_var = next((f"$({k})" for k, v in fields.items() if v == "metadata.name"), None)

    def expand(value: str, pod: str) -> str:
        def sub(m):
            field = fields.get(m.group(1))
            if field == "metadata.name":
                return pod
            if field == "metadata.namespace" and namespace:
                return namespace
            c.error(where, f"$({m.group(1)}) is no pod name or namespace from the downward API")
            return m.group(0)
        return re.sub(r"\$\(([A-Za-z_][A-Za-z0-9_]*)\)", sub, value)

    if not pod_var or f.get("name") != pod_var:
        c.error(where, f"--name {f.get('name')!r} must be the pod's name ($(VAR) set from metadata.name)")
    cports = {p["containerPort"] for p in ct.get("ports", [])}
    listen = {}
    for flag in ("listen-client-urls", "listen-peer-urls", "listen-metrics-urls"):
        for url in filter(None, f.get(flag, "").split(",")):
            hp = split_address(url)
            if not hp or hp[0] in ("127.0.0.1", "localhost"):
                c.error(where, f"--{flag} {url!r}: not an address other pods (and the kubelet) reach")
            elif hp[1] not in cports:
                c.error(where, f"--{flag} {url!r}: port {hp[1]} is not a container port {sorted(cports)}")
            else:
                listen[flag] = hp[1]
    entries = dict(e.split("=", 1) for e in f.get("initial-cluster", "").split(",") if "=" in e)
    if sorted(entries) != sorted(members):
        c.error(where, f"--initial-cluster names {sorted(entries)}, not the pods {members}")
    for m in members:
        for flag, port_flag, url in (
            ("initial-cluster", "listen-peer-urls", entries.get(m, "")),
            ("initial-advertise-peer-urls", "listen-peer-urls", f.get("initial-advertise-peer-urls", "")),
            ("advertise-client-urls", "listen-client-urls", f.get("advertise-client-urls", "")),
        ):
            url = expand(url, m)
            hp = split_address(url)
            if not hp:
                c.error(where, f"{m}: --{flag} {url!r} is not a URL host:port")
                continue
            if not (hp[0] == f"{m}.{svc}" or hp[0].startswith(f"{m}.{svc}.")):
                c.error(where, f"{m}: --{flag} {url!r} does not name the pod by its stable name {m}.{svc}")
            problem = resolve(*hp)
            if problem:
                c.error(where, f"{m}: --{flag} {url!r}: {problem}")
            if hp[1] != listen.get(port_flag):
                c.error(where, f"{m}: --{flag} {url!r}: port {hp[1]} is not the one of --{port_flag}")
        if expand(f.get("initial-advertise-peer-urls", ""), m) != expand(entries.get(m, ""), m):
            c.error(where, f"{m}: --initial-advertise-peer-urls is not its --initial-cluster entry")
    if f.get("initial-cluster-state", "new") != "new":
        c.error(where, "--initial-cluster-state must be new (it is only read on a member's first start)")
    claims = claim_templates(w)
    data_dir = f.get("data-dir", "")
    mount = next(
        (m for m in ct.get("volumeMounts", [])
         if m["name"] in claims and (data_dir + "/").startswith(m["mountPath"].rstrip("/") + "/")),
        None,
    )
    if not mount:
        c.error(where, f"--data-dir {data_dir!r} is not on a volumeClaimTemplate's volume")
    else:
        size = quantity(claims[mount["name"]]["spec"]["resources"]["requests"]["storage"])
        quota = int(f.get("quota-backend-bytes", 2 * 1024**3))  # etcd's default: 2 GiB
        if quota >= size:
            c.error(where, f"--quota-backend-bytes {quota} is not below the volume's {size:.0f} bytes "
                    "(the WAL and snapshots need room too)")
    labels = spec["template"]["metadata"].get("labels", {})
    pdbs = [
        p for p in objects.values()
        if p["kind"] == "PodDisruptionBudget"
        and all(labels.get(k) == v for k, v in p["spec"]["selector"].get("matchLabels", {}).items())
    ]
    quorum = n // 2 + 1

    def pods(value) -> int:  # an int or a percentage of the replicas (rounded up, as Kubernetes does)
        text = str(value)
        return -(-n * int(text[:-1]) // 100) if text.endswith("%") else int(text)

    if not any(
        ("maxUnavailable" in p["spec"] and pods(p["spec"]["maxUnavailable"]) <= n - quorum)
        or ("minAvailable" in p["spec"] and pods(p["spec"]["minAvailable"]) >= quorum)
        for p in pdbs
    ):
        c.error(where, f"no PodDisruptionBudget keeps a quorum ({quorum} of {n}) of its pods")
    c.ok(f"{where}: {n} members {members} bootstrapped by their stable DNS names, data on their volumes, quorum kept by a disruption budget")


def mounted_config(doc: dict, objects: dict) -> tuple[str, str, dict] | None:
    """The service's TOML: (ConfigMap key, mount path, ConfigMap), from --config's path."""
    pod = doc["spec"]["template"]["spec"]
    ct = pod["containers"][0]
    args = ct.get("command", []) + ct.get("args", [])
    if "--config" not in args:
        return None
    path = args[args.index("--config") + 1]
    volumes = {v["name"]: v for v in pod.get("volumes", [])}
    for m in ct.get("volumeMounts", []):
        v = volumes.get(m["name"], {})
        if "configMap" not in v:
            continue
        cm = objects.get(("ConfigMap", v["configMap"]["name"]))
        if not cm:
            continue
        if m.get("subPath") and m["mountPath"] == path:
            return m["subPath"], path, cm
        if not m.get("subPath") and path.startswith(m["mountPath"].rstrip("/") + "/"):
            key = path[len(m["mountPath"].rstrip("/")) + 1 :]
            if key in cm.get("data", {}):
                return key, path, cm
    return None


def secret_mounts(doc: dict, objects: dict) -> dict[str, tuple[str, dict]]:
    """Mounted Secret files: path -> (key, Secret)."""
    pod = doc["spec"]["template"]["spec"]
    ct = pod["containers"][0]
    volumes = {v["name"]: v for v in pod.get("volumes", [])}
    out = {}
    for m in ct.get("volumeMounts", []):
        v = volumes.get(m["name"], {})
        if "secret" in v:
            sec = objects.get(("Secret", v["secret"]["secretName"]))
            if sec:
                for key in sec.get("data", {}):
                    out[f"{m['mountPath'].rstrip('/')}/{key}"] = (key, sec)
    return out


def secret_value(sec: dict, key: str) -> str:
    return base64.b64decode(sec["data"][key]).decode()


# --- configuration ---------------------------------------------------------------------


def split_address(address: str) -> tuple[str, int] | None:
    m = re.fullmatch(r"(?:https?://)?([A-Za-z0-9.-]+):(\d+)/?", address)
    return (m.group(1), int(m.group(2))) if m else None


def client_addresses(svc: str, cfg: dict) -> list[tuple[str, str]]:
    table = cfg.get(svc, {})
    out = [(f"{svc}.{k}", v) for k, v in table.items() if k.endswith("_address")]
    if svc == "gateway":
        for i, r in enumerate(table.get("robots", [])):
            for backend in ("simulator", "arcos"):
                if backend in r:
                    out.append((f"gateway.robots[{i}].{backend}.address", r[backend]["address"]))
    return out


def check_config(
    c: Checker,
    where: str,
    svc: str,
    text: str,
    port: int,
    resolve,  # (host, port) -> error message or None
) -> dict | None:
    try:
        cfg = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        c.error(where, f"TOML: {e}")
        return None
    for table in cfg:
        if table not in ("server", "log", "telemetry", svc):
            c.error(where, f"[{table}]: the service accepts only [server], [log], [telemetry] and [{svc}]")
    listen = cfg.get("server", {}).get("listen", "")
    hp = split_address(listen)
    if not hp or hp[1] != port:
        c.error(where, f"server.listen {listen!r} does not listen on the container's port {port}")
    elif hp[0] in ("127.0.0.1", "localhost"):
        c.error(where, f"server.listen {listen!r} is loopback only: unreachable from other pods")
    for field, address in client_addresses(svc, cfg):
        hp = split_address(address)
        if not hp:
            c.error(where, f"{field} {address!r} is not host:port")
            continue
        problem = resolve(*hp)
        if problem:
            c.error(where, f"{field} {address!r}: {problem}")
    return cfg


STORE_KINDS = ("files", "etcd")


def check_store(c: Checker, where: str, cfg: dict, resolve, secret_files: set[str] | None, is_etcd=None) -> str:
    """planner.store: `files` (the default) or `etcd`. With etcd, every endpoint is an
    http(s):// URL naming an etcd of the render (its Service or a member's pod DNS name, on a
    port it serves) or, for one outside the render, https:// with a client certificate
    (planner.store.tls ca, cert and key) whose files are keys of a mounted Secret
    (`secret_files`; None: not checked). `is_etcd(host)`: whether a name of the render is an
    etcd's (None: not checked). Returns what the store is, for the report."""
    store = cfg.get("planner", {}).get("store", {})
    kind = store.get("kind", "files")
    if kind not in STORE_KINDS:
        c.error(where, f"planner.store.kind {kind!r}: one of {', '.join(STORE_KINDS)}")
        return "?"
    if kind == "files":
        return "map store: files in planner.data_dir"
    endpoints = store.get("endpoints")
    if not isinstance(endpoints, list) or not endpoints:
        c.error(where, "planner.store.endpoints must list etcd's client URLs with kind = \"etcd\"")
        return "?"
    tls = store.get("tls", {})
    client_cert = all(tls.get(k) for k in ("ca", "cert", "key"))
    inside, outside = [], []
    for e in endpoints:
        hp = split_address(e) if isinstance(e, str) and re.match(r"https?://", e) else None
        if not hp:
            c.error(where, f"planner.store.endpoints: {e!r} is not an http:// or https:// URL host:port")
            continue
        problem = resolve(*hp)
        if problem is None:
            inside.append(e)
            if is_etcd and not is_etcd(hp[0]):
                c.error(where, f"planner.store.endpoints {e!r}: that Service selects no etcd pod")
        elif e.startswith("https://") and client_cert:
            outside.append(e)
        else:
            c.error(
                where,
                f"planner.store.endpoints {e!r}: {problem} (an etcd outside the render is reached "
                "with https:// and a client certificate: planner.store.tls ca, cert and key)",
            )
    if inside and outside:
        c.error(where, f"planner.store.endpoints mix members of the render {inside} and others {outside}")
    for k in ("ca", "cert", "key"):
        if tls.get(k) and secret_files is not None and tls[k] not in secret_files:
            c.error(where, f"planner.store.tls.{k} {tls[k]} is no key of a mounted Secret")
    prefix = store.get("prefix", "/rumbo/maps/")
    if not (isinstance(prefix, str) and prefix.startswith("/") and prefix.endswith("/")):
        c.error(where, f"planner.store.prefix {prefix!r} should start and end with / (a key is prefix + map id)")
    if outside:
        return f"map store: etcd outside the render, {len(outside)} endpoints over TLS with a client certificate"
    return f"map store: etcd of the render, {len(inside)} endpoints"


def service_resolver(label: str, docs: list[dict], namespace: str | None):
    """(host, port) -> problem, for Kubernetes Service DNS names of this render."""
    services = {d["metadata"]["name"]: d for d in docs if d["kind"] == "Service"}
    statefulsets = [d for d in docs if d["kind"] == "StatefulSet"]
    suffixes = [""]
    if namespace:
        suffixes += [f".{namespace}", f".{namespace}.svc", f".{namespace}.svc.cluster.local"]

    def resolve(host: str, port: int) -> str | None:
        for name, s in services.items():
            if any(host == name + suf for suf in suffixes):
                ports = [p["port"] for p in s["spec"]["ports"]]
                return None if port in ports else f"Service {name} serves {ports}, not {port}"
        # <pod>.<headless service>: a pod of a StatefulSet whose serviceName it is
        for name, s in services.items():
            if s["spec"].get("clusterIP") != "None":
                continue
            for suf in suffixes:
                if not host.endswith("." + name + suf):
                    continue
                pod = host[: -len("." + name + suf)]
                pods = [
                    f"{w['metadata']['name']}-{i}"
                    for w in statefulsets
                    if w["spec"].get("serviceName") == name
                    for i in range(w["spec"].get("replicas", 1))
                ]
                if pod not in pods:
                    return f"{pod} is no pod of the headless Service {name} (its StatefulSet pods: {pods})"
                ports = [p["port"] for p in s["spec"]["ports"]]
                return None if port in ports else f"Service {name} serves {ports}, not {port}"
        return f"no Service {host} in {label}"

    return resolve


def check_overlay(c: Checker, label: str, docs: list[dict], bins: Path | None) -> list[dict]:
    objects = index(docs)
    namespaces = {d["metadata"].get("namespace") for d in docs if d["kind"] != "Namespace"}
    if len(namespaces) != 1 or None in namespaces:
        c.error(label, f"every object needs the one namespace; found {namespaces}")
    namespace = next(iter(namespaces - {None}), None)
    if namespace and ("Namespace", namespace) not in objects:
        c.error(label, f"no Namespace {namespace}")
    workloads = [d for d in docs if d["kind"] in WORKLOADS]
    by_service = {}
    for svc in SERVICES:
        ws = [w for w in workloads if w["metadata"]["name"] == f"rumbo-{svc}"]
        if len(ws) != 1:
            c.error(label, f"expected one workload rumbo-{svc}, found {len(ws)}")
            continue
        by_service[svc] = ws[0]
        if ("Service", f"rumbo-{svc}") not in objects:
            c.error(label, f"no Service rumbo-{svc}")
    for w in workloads:
        check_workload(c, label, w, objects)

    # Services select pods and name their ports.
    for s in (d for d in docs if d["kind"] == "Service"):
        where = f"{label}: {kn(s)}"
        sel = s["spec"].get("selector", {})
        pods = [
            w for w in workloads
            if sel and all(w["spec"]["template"]["metadata"]["labels"].get(k) == v for k, v in sel.items())
        ]
        if not pods:
            c.error(where, f"selector {sel} selects no pod template")
        for p in s["spec"]["ports"]:
            tp = p.get("targetPort", p["port"])
            for w in pods:
                cports = [cp for ct in w["spec"]["template"]["spec"]["containers"] for cp in ct.get("ports", [])]
                if not any(cp.get("name") == tp or cp["containerPort"] == tp for cp in cports):
                    c.error(where, f"targetPort {tp!r} is no port of {kn(w)}")
    for w in (d for d in workloads if d["kind"] == "StatefulSet"):
        hs = objects.get(("Service", w["spec"].get("serviceName", "")))
        if not hs or hs["spec"].get("clusterIP") != "None":
            c.error(f"{label}: {kn(w)}", f"serviceName {w['spec'].get('serviceName')!r} is no headless Service")

    # Autoscalers and disruption budgets.
    for h in (d for d in docs if d["kind"] == "HorizontalPodAutoscaler"):
        where = f"{label}: {kn(h)}"
        ref = h["spec"]["scaleTargetRef"]
        target = objects.get((ref["kind"], ref["name"]))
        if not target:
            c.error(where, f"scaleTargetRef {ref['kind']}/{ref['name']} does not exist")
        else:
            for ct in target["spec"]["template"]["spec"]["containers"]:
                if "cpu" not in ct.get("resources", {}).get("requests", {}):
                    c.error(where, "CPU utilization needs a CPU request on every container")
            if target["spec"].get("replicas", 1) < h["spec"].get("minReplicas", 1):
                c.error(where, "the target starts below minReplicas")
        if h["spec"].get("minReplicas", 1) > h["spec"]["maxReplicas"]:
            c.error(where, "minReplicas > maxReplicas")
    for p in (d for d in docs if d["kind"] == "PodDisruptionBudget"):
        sel = p["spec"]["selector"].get("matchLabels", {})
        if not any(all(w["spec"]["template"]["metadata"]["labels"].get(k) == v for k, v in sel.items()) for w in workloads):
            c.error(f"{label}: {kn(p)}", f"selector {sel} selects no pod template")

    # Tokens: every key of a Secret the gateway mounts, and every Secret key given to a
    # service as *_TOKEN (other Secrets, e.g. certificates, are not tokens).
    token_keys = set()
    if "gateway" in by_service:
        token_keys |= {(sec["metadata"]["name"], k) for k, sec in secret_mounts(by_service["gateway"], objects).values()}
    for w in workloads:
        for ct in w["spec"]["template"]["spec"]["containers"]:
            for e in ct.get("env", []):
                ref = e.get("valueFrom", {}).get("secretKeyRef")
                if ref and e["name"].endswith("_TOKEN"):
                    token_keys.add((ref["name"], ref["key"]))
    for s in (d for d in docs if d["kind"] == "Secret"):
        for key in s.get("data", {}):
            if (s["metadata"]["name"], key) in token_keys and not TOKEN_RE.match(secret_value(s, key)):
                c.error(f"{label}: {kn(s)}", f"key {key}: a token is 8+ printable characters, no space or newline (what the gateway accepts)")

    # Network policies select pods, and admit ports those pods have.
    for n in (d for d in docs if d["kind"] == "NetworkPolicy"):
        where = f"{label}: {kn(n)}"
        targets = selected(workloads, n["spec"]["podSelector"].get("matchLabels", {}))
        if not targets:
            c.error(where, "podSelector selects no pod template")
        cports = {
            x for w in targets for ct in w["spec"]["template"]["spec"]["containers"]
            for cp in ct.get("ports", []) for x in (cp["containerPort"], cp.get("name"))
        }
        for rule in n["spec"].get("ingress", []):
            for peer in rule.get("from", []):
                if "podSelector" in peer and not selected(workloads, peer["podSelector"].get("matchLabels", {})):
                    c.error(where, f"from podSelector {peer['podSelector']} selects no pod template")
            for port in rule.get("ports", []):
                if port.get("port") not in cports:
                    c.error(where, f"port {port.get('port')!r} is no port of the pods it selects")

    # Configuration files.
    resolve = service_resolver(label, docs, namespace)
    for w in workloads:
        if runs_etcd(w):
            check_etcd(c, label, w, objects, namespace, resolve)
    etcd_services = [
        d["metadata"]["name"] for d in docs
        if d["kind"] == "Service" and any(runs_etcd(w) for w in selected(workloads, d["spec"].get("selector", {})))
    ]
    suffixes = [""] + ([f".{namespace}", f".{namespace}.svc", f".{namespace}.svc.cluster.local"] if namespace else [])

    def is_etcd(host: str) -> bool:
        return any(host == n + suf or host.endswith(f".{n}{suf}") for n in etcd_services for suf in suffixes)
    for svc, w in by_service.items():
        where = f"{label}: {kn(w)}"
        found = mounted_config(w, objects)
        if not found:
            c.error(where, "--config does not name a file of a mounted ConfigMap")
            continue
        key, path, cm = found
        cfg = check_config(c, f"{where} {path}", svc, cm["data"][key], SERVICES[svc], resolve)
        if cfg is None:
            continue
        env = pod_environment(c, where, w, objects)
        if svc == "gateway":
            mounts = secret_mounts(w, objects)
            for i, t in enumerate(cfg.get("gateway", {}).get("tokens", [])):
                if "token_file" in t and t["token_file"] not in mounts:
                    c.error(where, f"gateway.tokens[{i}].token_file {t['token_file']} is no mounted Secret key")
                if "token_env" in t and t["token_env"] not in env:
                    c.error(where, f"gateway.tokens[{i}].token_env {t['token_env']} is not set")
        store = ""
        if svc == "planner":
            data_dir = env.get("RUMBO_PLANNER_DATA_DIR", cfg.get("planner", {}).get("data_dir", ""))
            mounts = [m["mountPath"] for m in w["spec"]["template"]["spec"]["containers"][0].get("volumeMounts", [])]
            if data_dir and data_dir not in mounts:
                c.error(where, f"planner.data_dir {data_dir} is not a mounted (writable) volume")
            if any(k.startswith("RUMBO_PLANNER_STORE__") for k in env):
                c.error(where, "the map store is set in the configuration file here ([planner.store]), not by RUMBO_PLANNER_STORE__*")
            store = "; " + check_store(c, f"{where} {path}", cfg, resolve, set(secret_mounts(w, objects)), is_etcd)
        c.ok(f"{label}: {kn(w)}: {path} (tables, listen port, client addresses by Service name{store})")
        if bins:
            # Files the pod mounts from Secrets (gateway tokens, client certificates).
            files = {p: secret_value(sec, k) for p, (k, sec) in secret_mounts(w, objects).items()}
            run_binary(c, f"{label}: {kn(w)}", bins, svc, cm["data"][key], env, files)
    return workloads


def pod_environment(c: Checker, where: str, w: dict, objects: dict) -> dict[str, str]:
    """The environment the manifest gives the first container (secrets and pod fields resolved)."""
    env = {}
    for e in w["spec"]["template"]["spec"]["containers"][0].get("env", []):
        if "value" in e:
            env[e["name"]] = e["value"]
        elif "secretKeyRef" in e.get("valueFrom", {}):
            ref = e["valueFrom"]["secretKeyRef"]
            sec = objects.get(("Secret", ref["name"]))
            if sec and ref["key"] in sec.get("data", {}):
                env[e["name"]] = secret_value(sec, ref["key"])
        elif "fieldRef" in e.get("valueFrom", {}):
            field = e["valueFrom"]["fieldRef"]["fieldPath"]
            env[e["name"]] = {"metadata.name": w["metadata"]["name"] + "-0"}.get(field, "x")
    return env


# --- running the real binaries --------------------------------------------------------


def run_binary(
    c: Checker, where: str, bins: Path, svc: str, toml: str, env: dict[str, str], secret_files: dict[str, str]
) -> None:
    """Starts rumbo-<svc> with this configuration on a free loopback port; it must print
    `listening on` and exit 0 on SIGTERM. Paths the pod mounts are redirected to a temporary
    directory: files of Secrets (gateway tokens, client certificates; rewritten in the TOML)
    and the planner's data_dir (environment). An etcd map store is not reached either: its
    endpoints become a closed loopback port and the planner starts degraded (without maps)."""
    binary = bins / f"rumbo-{svc}"
    with tempfile.TemporaryDirectory(prefix=f"rumbo-deploy-{svc}-") as tmp:
        for i, (path, value) in enumerate(sorted(secret_files.items())):
            local = Path(tmp) / f"secret-{i}"
            local.write_text(value)
            toml = toml.replace(f'"{path}"', f'"{local}"')
        # Peers are not resolved or reached here: every rumbo-* address becomes a closed
        # loopback port (the names were checked against the Services above).
        toml = re.sub(r'"(https?://)?rumbo-[A-Za-z0-9.-]+:\d+"', lambda m: f'"{m.group(1) or ""}127.0.0.1:9"', toml)
        run_env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": tmp, **env}
        store = tomllib.loads(toml).get("planner", {}).get("store", {}) if svc == "planner" else {}
        if store.get("kind") == "etcd":
            for e in store.get("endpoints", []):
                scheme = "https://" if e.startswith("https://") else "http://"
                if f'"{e}"' not in toml:
                    c.error(where, f"cannot redirect planner.store.endpoints {e!r} (write it as a \"string\")")
                    return
                toml = toml.replace(f'"{e}"', f'"{scheme}127.0.0.1:9"')
            run_env["RUMBO_PLANNER_STORE__START_DEGRADED"] = "true"
        config = Path(tmp) / f"{svc}.toml"
        config.write_text(toml)
        if svc == "planner":
            run_env["RUMBO_PLANNER_DATA_DIR"] = str(Path(tmp) / "maps")
        proc = subprocess.Popen(
            [str(binary), "--config", str(config), "--listen", "127.0.0.1:0", "--log-level", "warn"],
            env=run_env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        deadline = time.monotonic() + 20
        listening = None
        buf = b""
        while time.monotonic() < deadline and listening is None:
            ready, _, _ = select.select([proc.stdout], [], [], 0.2)
            if ready:
                chunk = os.read(proc.stdout.fileno(), 4096)
                if not chunk:
                    break
                buf += chunk
                m = re.search(rb"listening on (\S+)", buf)
                if m:
                    listening = m.group(1).decode()
            elif proc.poll() is not None:
                break
        if listening is None:
            proc.kill()
            _, err = proc.communicate(timeout=5)
            c.error(where, f"rumbo-{svc} refused the configuration (exit {proc.returncode}): {err.decode().strip()[-600:]}")
            return
        proc.send_signal(signal.SIGTERM)
        try:
            _, err = proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
            c.error(where, f"rumbo-{svc} did not exit within 10 s of SIGTERM")
            return
        if proc.returncode != 0:
            c.error(where, f"rumbo-{svc} exited {proc.returncode} after SIGTERM: {err.decode().strip()[-600:]}")
            return
        c.ok(f"{where}: {binary} accepted the configuration (listening on {listening}) and drained on SIGTERM")


# --- overlay-specific expectations ------------------------------------------------------


def planner_config(docs: list[dict]) -> dict | None:
    """The planner's TOML settings of a render (its mounted --config), parsed."""
    objects = index(docs)
    w = objects.get(("Deployment", "rumbo-planner"))
    found = w and mounted_config(w, objects)
    if not found:
        return None
    key, _, cm = found
    try:
        return tomllib.loads(cm["data"][key])
    except tomllib.TOMLDecodeError:
        return None  # reported by check_config


def check_lab(c: Checker, docs: list[dict]) -> None:
    for w in (d for d in docs if d["kind"] in WORKLOADS):
        if w["spec"].get("replicas") != 1:
            c.error(f"lab: {kn(w)}", f"replicas {w['spec'].get('replicas')}, expected 1")
    if any(d["kind"] == "HorizontalPodAutoscaler" for d in docs):
        c.error("lab", "no autoscaler expected")
    cfg = planner_config(docs) or {}
    if cfg.get("planner", {}).get("store", {}).get("kind", "files") != "files":
        c.error("lab", "the lab's planner keeps its maps in files (planner.store.kind = \"files\", the default)")
    if any(runs_etcd(w) for w in docs if w["kind"] in WORKLOADS):
        c.error("lab", "no etcd expected")
    c.ok("lab: one replica of each service, no autoscaler, the planner's maps in files (no etcd)")


def check_fleet(c: Checker, label: str, docs: list[dict], lab: list[dict] | None) -> None:
    objects = index(docs)
    for svc in ("planner", "trajectory"):
        hpa = objects.get(("HorizontalPodAutoscaler", f"rumbo-{svc}"))
        if not hpa or hpa["apiVersion"] != "autoscaling/v2":
            c.error(label, f"no autoscaling/v2 HorizontalPodAutoscaler for rumbo-{svc}")
        elif hpa["spec"]["maxReplicas"] <= 1:
            c.error(label, f"rumbo-{svc} autoscaler does not scale")
    sts = objects.get(("StatefulSet", "rumbo-controller"))
    if not sts or sts["spec"].get("replicas", 1) < 2:
        c.error(label, "the controller must be a StatefulSet of 2 or more replicas")
    for svc in ("gateway", "simulator"):
        w = objects.get(("Deployment", f"rumbo-{svc}"))
        if w and (w["spec"].get("replicas") != 1 or w["spec"].get("strategy", {}).get("type") != "Recreate"):
            c.error(label, f"rumbo-{svc} must be one replica with strategy Recreate (it owns its robots)")
    if sts and lab:
        base = index(lab).get(("Deployment", "rumbo-controller"))
        if not base or base["spec"]["template"] != sts["spec"]["template"]:
            c.error(label, "StatefulSet rumbo-controller's pod template differs from the base Deployment's")
        else:
            c.ok(f"{label}: the controller StatefulSet's pod template is the base Deployment's")

    # The planners share their maps: every replica reads and watches one etcd.
    cfg = planner_config(docs)
    store = (cfg or {}).get("planner", {}).get("store", {})
    if store.get("kind") != "etcd":
        c.error(label, "the planners of a fleet share their maps: planner.store.kind = \"etcd\"")
    etcds = [w for w in docs if w["kind"] in WORKLOADS and runs_etcd(w)]
    for w in etcds:
        svc = w["spec"].get("serviceName", "")
        members = {f"{w['metadata']['name']}-{i}" for i in range(w["spec"].get("replicas", 1))}
        named = {
            hp[0].split(".")[0] for e in store.get("endpoints", [])
            if (hp := split_address(e)) and "." in hp[0] and hp[0].split(".")[1] == svc
        }
        if named and named != members:
            c.error(label, f"planner.store.endpoints name the members {sorted(named)} of {kn(w)}, not all of {sorted(members)} (no failover to the others)")
    # Its configuration is the base's (the lab's) plus [planner.store]: nothing else drifts.
    base_cfg = planner_config(lab) if lab else None
    if cfg and base_cfg:
        mine = {**cfg, "planner": {k: v for k, v in cfg.get("planner", {}).items() if k != "store"}}
        base_cfg = {**base_cfg, "planner": {k: v for k, v in base_cfg.get("planner", {}).items() if k != "store"}}
        if mine != base_cfg:
            diff = sorted(
                f"{t}.{k}" for t in set(mine) | set(base_cfg)
                for k in set(mine.get(t, {})) | set(base_cfg.get(t, {}))
                if mine.get(t, {}).get(k) != base_cfg.get(t, {}).get(k)
            )
            c.error(label, f"the planner's settings differ from the base's in more than [planner.store]: {diff}")
        else:
            c.ok(f"{label}: the planner's settings are the base's plus [planner.store]")
    where = f"its own etcd {[kn(w) for w in etcds]}" if etcds else "an etcd outside the render"
    c.ok(f"{label}: autoscaled planner and trajectory sharing their maps through {where}, controller StatefulSet, one gateway and simulator")


# --- compose --------------------------------------------------------------------------


def check_compose(c: Checker, path: Path, bins: Path | None) -> None:
    doc = yaml.safe_load(path.read_text())
    services = doc.get("services", {})
    names = set(services)

    def resolve(host: str, port: int) -> str | None:
        if host not in names:
            return f"no compose service {host}"
        svc = host.removeprefix("rumbo-")
        return None if SERVICES.get(svc) == port else f"{host} listens on {SERVICES.get(svc)}, not {port}"

    for svc, port in SERVICES.items():
        name = f"rumbo-{svc}"
        s = services.get(name)
        if not s:
            c.error("compose", f"no service {name}")
            continue
        where = f"compose: {name}"
        user = str(s.get("user", ""))
        if not user or user.split(":")[0] in ("0", "root"):
            c.error(where, "must run as a non-root user")
        if s.get("read_only") is not True:
            c.error(where, "read_only must be true")
        if "ALL" not in s.get("cap_drop", []):
            c.error(where, "cap_drop must contain ALL")
        if "no-new-privileges:true" not in s.get("security_opt", []):
            c.error(where, "security_opt must contain no-new-privileges:true")
        cmd = s.get("command", [])
        if not cmd or not cmd[0].endswith(f"/rumbo-{svc}") or "--config" not in cmd:
            c.error(where, f"command {cmd} does not run rumbo-{svc} --config FILE")
            continue
        target = cmd[cmd.index("--config") + 1]
        source = None
        for v in s.get("volumes", []):
            if isinstance(v, str):
                parts = v.split(":")
                src, dst = parts[0], parts[1]
            else:
                src, dst = v.get("source"), v.get("target")
            if dst == target:
                source = Path(src)
        if source is None or not source.is_file():
            c.error(where, f"--config {target}: no bind-mounted file (source {source})")
            continue
        env = {k: str(v) for k, v in (s.get("environment") or {}).items()}
        cfg = check_config(c, f"{where} {source}", svc, source.read_text(), port, resolve)
        if cfg and svc == "planner":
            check_store(c, f"{where} {source}", cfg, resolve, None)
        published = [str(p) for p in s.get("ports", [])]
        if not any(re.search(rf":{port}(/tcp)?$", p) or p.endswith(f":{port}") for p in published):
            c.error(where, f"port {port} is not published ({published})")
        if cfg and svc == "gateway":
            for i, t in enumerate(cfg.get("gateway", {}).get("tokens", [])):
                if "token_env" in t and t["token_env"] not in env:
                    c.error(where, f"gateway.tokens[{i}].token_env {t['token_env']} is not in its environment")
                if "token_file" in t:
                    c.error(where, f"gateway.tokens[{i}].token_file: compose gives the gateway no token files")
        for k, v in env.items():
            if k.endswith("_GATEWAY_TOKEN") and not TOKEN_RE.match(v):
                c.error(where, f"{k}: a token is 8+ printable characters, no space")
        c.ok(f"compose: {name}: non-root, read-only, no capabilities; {source} (tables, listen port, addresses by service name)")
        if cfg and bins:
            run_binary(c, where, bins, svc, source.read_text(), env, {})


def check_dockerfile(c: Checker, path: Path, compose: Path | None) -> None:
    """The image holds every service's binary where the manifests run it, as a non-root user."""
    text = path.read_text()
    for svc in SERVICES:
        if f"-p rumbo-{svc}" not in text or f"target/release/rumbo-{svc}" not in text:
            c.error(str(path), f"does not build and install rumbo-{svc}")
    if "COPY --from=build /out/ /usr/local/bin/" not in text:
        c.error(str(path), "does not install the binaries in /usr/local/bin (where the manifests run them)")
    users = re.findall(r"^USER\s+(\S+)", text, re.M)
    if not users or users[-1].split(":")[0] in ("0", "root"):
        c.error(str(path), "the final stage must switch to a numeric non-root USER")
    images = {s.get("image") for s in yaml.safe_load(compose.read_text())["services"].values()} if compose else set()
    tag = re.search(r"-t (\S+) \.", text)
    if compose and tag and images != {tag.group(1)}:
        c.error(str(path), f"builds {tag.group(1)}, compose runs {images}")
    c.ok(f"{path.name}: builds and installs the five services in /usr/local/bin, runs as USER {users[-1] if users else '?'}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--k8s-version", action="append", required=True)
    ap.add_argument("--overlay", action="append", default=[], help="NAME=rendered.yaml")
    ap.add_argument("--compose", type=Path, help="the resolved compose file")
    ap.add_argument("--dockerfile", type=Path, help="the image's Dockerfile")
    ap.add_argument("--bin-dir", type=Path, help="directory of the built rumbo-* binaries")
    a = ap.parse_args()
    c = Checker()
    rendered = {}
    for spec in a.overlay:
        label, _, file = spec.partition("=")
        docs = load_docs(Path(file))
        if not docs:
            c.error(label, f"{file} holds no object")
            continue
        rendered[label] = docs
        check_schemas(c, label, docs, a.k8s_version)
        check_overlay(c, label, docs, a.bin_dir)
    if "lab" in rendered:
        check_lab(c, rendered["lab"])
    for label, docs in rendered.items():
        # the fleet overlay, and the fleet with a component (validate-deploy.sh: fleet+<component>)
        if label == "fleet" or label.startswith("fleet+"):
            check_fleet(c, label, docs, rendered.get("lab"))
    if a.compose:
        check_compose(c, a.compose, a.bin_dir)
    if a.dockerfile:
        check_dockerfile(c, a.dockerfile, a.compose)
    for line in c.checked:
        print(f"  ok   {line}")
    for line in c.errors:
        print(f"  FAIL {line}", file=sys.stderr)
    print(f"deploy checks: {len(c.checked)} ok, {len(c.errors)} failing")
    return 1 if c.errors else 0


if __name__ == "__main__":
    sys.exit(main())
