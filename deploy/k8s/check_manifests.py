#!/usr/bin/env python3
"""Checks the rendered rumbo manifests (called by scripts/validate-deploy.sh).

For each rendered overlay (a multi-document YAML file from `kustomize build`):

* every object against the Kubernetes OpenAPI schemas of each `--k8s-version`, strictly
  (unknown fields are errors; so is a kind/apiVersion that has no schema there);
* the rules the schemas cannot express: non-root read-only containers, probes on the gRPC
  port, requests and limits, `enableServiceLinks: false`, every ConfigMap, Secret, key,
  volume and port that is referred to exists, Services select pods and name their ports,
  the autoscalers and disruption budgets match workloads;
* the TOML file of every ConfigMap: only the tables the service accepts, the listen port
  is the container's port, every client address names a Service of the render on the
  port that Service serves, every gateway token file is a key of a mounted Secret, every
  token is a valid bearer token;
* with `--bin-dir` (the built binaries), each service started with its rendered
  configuration and the environment the manifest gives it: it must accept it (print
  `listening on`) and drain on SIGTERM (exit 0).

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
        for probe in ("startupProbe", "livenessProbe", "readinessProbe"):
            p = ct.get(probe)
            if not p and probe == "startupProbe":
                continue
            if not p or "grpc" not in p:
                c.error(cw, f"{probe} must be a grpc probe")
            elif p["grpc"]["port"] not in ports:
                c.error(cw, f"{probe} port {p['grpc']['port']} is not a container port {sorted(ports)}")
            elif p["grpc"].get("service", "") != "":
                c.error(cw, f"{probe} should check the server as a whole (service \"\")")
        for m in ct.get("volumeMounts", []):
            if m["name"] not in volumes:
                c.error(cw, f"volumeMount {m['name']}: no such volume")
            elif "subPath" in m and "configMap" in volumes[m["name"]]:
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
    c.ok(f"{label}: {kn(doc)}: non-root, read-only, no capabilities, gRPC probes, resources, references")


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


def service_resolver(label: str, docs: list[dict], namespace: str | None):
    """(host, port) -> problem, for Kubernetes Service DNS names of this render."""
    services = {d["metadata"]["name"]: d for d in docs if d["kind"] == "Service"}
    suffixes = [""]
    if namespace:
        suffixes += [f".{namespace}", f".{namespace}.svc", f".{namespace}.svc.cluster.local"]

    def resolve(host: str, port: int) -> str | None:
        for name, s in services.items():
            if any(host == name + suf for suf in suffixes):
                ports = [p["port"] for p in s["spec"]["ports"]]
                return None if port in ports else f"Service {name} serves {ports}, not {port}"
        # <pod>.<headless service>: StatefulSet pods
        for name, s in services.items():
            if s["spec"].get("clusterIP") == "None" and any(
                host.endswith("." + name + suf) for suf in suffixes
            ):
                return None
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

    # Tokens.
    for s in (d for d in docs if d["kind"] == "Secret"):
        for key in s.get("data", {}):
            if not TOKEN_RE.match(secret_value(s, key)):
                c.error(f"{label}: {kn(s)}", f"key {key}: a token is 8+ printable characters, no space or newline (what the gateway accepts)")

    # Configuration files.
    resolve = service_resolver(label, docs, namespace)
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
        if svc == "planner":
            data_dir = env.get("RUMBO_PLANNER_DATA_DIR", cfg.get("planner", {}).get("data_dir", ""))
            mounts = [m["mountPath"] for m in w["spec"]["template"]["spec"]["containers"][0].get("volumeMounts", [])]
            if data_dir and data_dir not in mounts:
                c.error(where, f"planner.data_dir {data_dir} is not a mounted (writable) volume")
        c.ok(f"{label}: {kn(w)}: {path} (tables, listen port, client addresses by Service name)")
        if bins:
            tokens = {}
            if svc == "gateway":
                tokens = {p: secret_value(sec, k) for p, (k, sec) in secret_mounts(w, objects).items()}
            run_binary(c, f"{label}: {kn(w)}", bins, svc, cm["data"][key], env, tokens)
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
    c: Checker, where: str, bins: Path, svc: str, toml: str, env: dict[str, str], token_files: dict[str, str]
) -> None:
    """Starts rumbo-<svc> with this configuration on a free loopback port; it must print
    `listening on` and exit 0 on SIGTERM. Paths the pod mounts are redirected to a temporary
    directory: token files (rewritten in the TOML) and the planner's data_dir (environment)."""
    binary = bins / f"rumbo-{svc}"
    with tempfile.TemporaryDirectory(prefix=f"rumbo-deploy-{svc}-") as tmp:
        for i, (path, value) in enumerate(sorted(token_files.items())):
            local = Path(tmp) / f"token-{i}"
            local.write_text(value)
            toml = toml.replace(f'"{path}"', f'"{local}"')
        # Peers are not resolved or reached here: every rumbo-* address becomes a closed
        # loopback port (the names were checked against the Services above).
        toml = re.sub(r'"(https?://)?rumbo-[A-Za-z0-9.-]+:\d+"', lambda m: f'"{m.group(1) or ""}127.0.0.1:9"', toml)
        config = Path(tmp) / f"{svc}.toml"
        config.write_text(toml)
        run_env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": tmp, **env}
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


def check_lab(c: Checker, docs: list[dict]) -> None:
    for w in (d for d in docs if d["kind"] in WORKLOADS):
        if w["spec"].get("replicas") != 1:
            c.error(f"lab: {kn(w)}", f"replicas {w['spec'].get('replicas')}, expected 1")
    if any(d["kind"] == "HorizontalPodAutoscaler" for d in docs):
        c.error("lab", "no autoscaler expected")
    c.ok("lab: one replica of each service, no autoscaler")


def check_fleet(c: Checker, docs: list[dict], lab: list[dict] | None) -> None:
    objects = index(docs)
    for svc in ("planner", "trajectory"):
        hpa = objects.get(("HorizontalPodAutoscaler", f"rumbo-{svc}"))
        if not hpa or hpa["apiVersion"] != "autoscaling/v2":
            c.error("fleet", f"no autoscaling/v2 HorizontalPodAutoscaler for rumbo-{svc}")
        elif hpa["spec"]["maxReplicas"] <= 1:
            c.error("fleet", f"rumbo-{svc} autoscaler does not scale")
    sts = objects.get(("StatefulSet", "rumbo-controller"))
    if not sts or sts["spec"].get("replicas", 1) < 2:
        c.error("fleet", "the controller must be a StatefulSet of 2 or more replicas")
    for svc in ("gateway", "simulator"):
        w = objects.get(("Deployment", f"rumbo-{svc}"))
        if w and (w["spec"].get("replicas") != 1 or w["spec"].get("strategy", {}).get("type") != "Recreate"):
            c.error("fleet", f"rumbo-{svc} must be one replica with strategy Recreate (it owns its robots)")
    if sts and lab:
        base = index(lab).get(("Deployment", "rumbo-controller"))
        if not base or base["spec"]["template"] != sts["spec"]["template"]:
            c.error("fleet", "StatefulSet rumbo-controller's pod template differs from the base Deployment's")
        else:
            c.ok("fleet: the controller StatefulSet's pod template is the base Deployment's")
    c.ok("fleet: autoscaled planner and trajectory, controller StatefulSet, one gateway and simulator")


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
    if "fleet" in rendered:
        check_fleet(c, rendered["fleet"], rendered.get("lab"))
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
