#!/usr/bin/python3
"""Renders deploy/k8s (the base through deploy/k8s itself, and each overlay) with `kubectl
kustomize` and checks the objects: their kinds, the references between them (selectors and
labels, serviceName, claim templates and mounts, ConfigMap keys, named ports and their uses),
the probes, the shard count in its two places. Exits 77 (ctest: skipped) without kubectl.

    /usr/bin/python3 tests/deploy/check_k8s.py deploy/k8s
"""
import shutil
import subprocess
import sys

try:
    import yaml
except ImportError:
    print("SKIP: python3-yaml is missing (.ci/deps installs it)")
    sys.exit(77)

# Each rendering and the shard count it must have.
RENDERINGS = {"": 3, "base": 3, "overlays/dev": 1, "overlays/prod": 20}
EXPECTED_KINDS = sorted(["ConfigMap", "Deployment", "Job", "NetworkPolicy", "NetworkPolicy",
                         "PodDisruptionBudget", "PodDisruptionBudget", "Service", "Service",
                         "StatefulSet"])

failures = []


def check(condition, message):
    if not condition:
        failures.append(message)
    return condition


def matches(selector, labels):
    return bool(selector) and all(labels.get(k) == v for k, v in selector.items())


def pod_spec(obj):
    if obj["kind"] in ("StatefulSet", "Deployment", "Job"):
        return obj["spec"]["template"]
    return None


def container_ports(template):
    return {p["name"]: p["containerPort"] for c in template["spec"]["containers"] for p in c.get("ports", [])}


def check_rendering(where, objects, shards):
    by_kind = {}
    for o in objects:
        by_kind.setdefault(o["kind"], []).append(o)
    kinds = sorted(o["kind"] for o in objects)
    check(kinds == EXPECTED_KINDS, f"{where}: kinds {kinds}, expected {EXPECTED_KINDS}")
    named = {(o["kind"], o["metadata"]["name"]): o for o in objects}
    workloads = [o for o in objects if pod_spec(o)]
    images = set()

    for w in workloads:
        t = pod_spec(w)
        labels = t["metadata"].get("labels", {})
        if w["kind"] != "Job":
            check(matches(w["spec"]["selector"]["matchLabels"], labels),
                  f"{where}: {w['metadata']['name']}'s selector does not match its pod labels")
        for c in t["spec"]["containers"]:
            images.add(c["image"])
            req = c.get("resources", {}).get("requests", {})
            check("cpu" in req and "memory" in req, f"{where}: {c['name']} has no cpu and memory requests")
            for ref in c.get("envFrom", []):
                name = ref["configMapRef"]["name"]
                check(("ConfigMap", name) in named, f"{where}: {c['name']} reads a missing ConfigMap {name}")
        sc = t["spec"].get("securityContext", {})
        check(sc.get("runAsNonRoot") is True and sc.get("runAsUser", 0) != 0,
              f"{where}: {w['metadata']['name']} may run as root")
    check(len(images) == 1, f"{where}: the workloads use several images {images}")

    # The shards.
    sts = named.get(("StatefulSet", "srd-shard"))
    if check(sts is not None, f"{where}: no StatefulSet srd-shard"):
        spec, t = sts["spec"], sts["spec"]["template"]
        check(spec["replicas"] == shards, f"{where}: {spec['replicas']} shards, expected {shards}")
        svc = named.get(("Service", spec["serviceName"]))
        if check(svc is not None, f"{where}: serviceName {spec['serviceName']} names no Service"):
            check(svc["spec"].get("clusterIP") == "None", f"{where}: the shards' Service is not headless")
            check(matches(svc["spec"]["selector"], t["metadata"]["labels"]),
                  f"{where}: the shards' Service does not select the shard pods")
        claims = [c["metadata"]["name"] for c in spec.get("volumeClaimTemplates", [])]
        c = t["spec"]["containers"][0]
        mounts = [m["name"] for m in c.get("volumeMounts", [])]
        check(claims and all(n in mounts for n in claims), f"{where}: claim templates {claims} not all mounted {mounts}")
        db = c["args"][c["args"].index("--db") + 1]
        check(any(db.startswith(m["mountPath"]) for m in c["volumeMounts"] if m["name"] in claims),
              f"{where}: the store {db} is not on the claimed volume")
        ports = container_ports(t)
        check("grpc" in ports, f"{where}: the shard has no port named grpc")
        for probe in ("readinessProbe", "livenessProbe"):
            p = c.get(probe, {})
            check(p.get("grpc", {}).get("port") == ports.get("grpc"),
                  f"{where}: the shard's {probe} is not a gRPC probe on its grpc port")
        listen = c["args"][c["args"].index("--listen") + 1]
        check(listen.endswith(f":{ports.get('grpc')}"), f"{where}: srd-server listens on {listen}, not its grpc port")
        grace = t["spec"].get("terminationGracePeriodSeconds", 30)
        check(grace >= 10, f"{where}: {grace} s grace is shorter than the drain (5 s + queued computations)")
        max_k = int(c["args"][c["args"].index("--max-k") + 1]) if "--max-k" in c["args"] else 100
        check(max_k >= 256, f"{where}: shards with --max-k {max_k}; the router's exact merge needs 256")

    # The router and its view of the shards.
    router = named.get(("Deployment", "srd-router"))
    if check(router is not None, f"{where}: no Deployment srd-router") and sts is not None:
        t = router["spec"]["template"]
        c = t["spec"]["containers"][0]
        env = {}
        for ref in c.get("envFrom", []):
            env.update(named.get(("ConfigMap", ref["configMapRef"]["name"]), {}).get("data", {}))
        args = [a.replace("$(SHARD_COUNT)", env.get("SHARD_COUNT", "?")).replace("$(SHARD_TEMPLATE)", env.get("SHARD_TEMPLATE", "?"))
                for a in c["args"]]
        count = int(args[args.index("--shard-count") + 1]) if "--shard-count" in args else -1
        check(count == sts["spec"]["replicas"], f"{where}: the router sees {count} shards, the StatefulSet has {sts['spec']['replicas']}")
        template = args[args.index("--shard-template") + 1] if "--shard-template" in args else ""
        shard_port = named[("Service", sts["spec"]["serviceName"])]["spec"]["ports"][0]["port"]
        expected = f"{sts['metadata']['name']}-{{i}}.{sts['spec']['serviceName']}:{shard_port}"
        check(template == expected, f"{where}: shard template {template!r}, the pods are {expected!r}")
        ports = container_ports(t)
        check(c.get("readinessProbe", {}).get("grpc", {}).get("port") == ports.get("grpc"),
              f"{where}: the router's readiness is not a gRPC probe on its grpc port")
        check("livenessProbe" in c, f"{where}: the router has no liveness probe")

    # Every Service selects pods that have the port it targets.
    for svc in by_kind.get("Service", []):
        targets = [pod_spec(w) for w in workloads if matches(svc["spec"]["selector"], pod_spec(w)["metadata"]["labels"])]
        if check(targets, f"{where}: Service {svc['metadata']['name']} selects no pods"):
            for p in svc["spec"]["ports"]:
                check(all(p["targetPort"] in container_ports(t) for t in targets),
                      f"{where}: Service {svc['metadata']['name']} targets a port its pods do not name: {p['targetPort']}")

    # Budgets and policies select existing pods; policy ports are named ports of those pods.
    for kind in ("PodDisruptionBudget", "NetworkPolicy"):
        for o in by_kind.get(kind, []):
            sel = o["spec"]["selector" if kind == "PodDisruptionBudget" else "podSelector"]["matchLabels"]
            targets = [pod_spec(w) for w in workloads if matches(sel, pod_spec(w)["metadata"]["labels"])]
            check(targets, f"{where}: {kind} {o['metadata']['name']} selects no pods")
            if kind == "NetworkPolicy":
                for rule in o["spec"].get("ingress", []):
                    for p in rule.get("ports", []):
                        check(all(p["port"] in container_ports(t) for t in targets),
                              f"{where}: NetworkPolicy {o['metadata']['name']} opens {p['port']}, not a port of its pods")
                    for peer in rule.get("from", []):
                        ps = peer.get("podSelector", {}).get("matchLabels")
                        check(ps is None or any(matches(ps, pod_spec(w)["metadata"]["labels"]) for w in workloads),
                              f"{where}: NetworkPolicy {o['metadata']['name']} admits pods that do not exist")

    # The ingestion Job talks to the router's Service.
    job = by_kind.get("Job", [None])[0]
    if job is not None and router is not None:
        c = job["spec"]["template"]["spec"]["containers"][0]
        cmd = c.get("command", []) + c.get("args", [])
        server = cmd[cmd.index("--server") + 1] if "--server" in cmd else ""
        rsvc = named.get(("Service", "srd-router"))
        check(rsvc is not None and server == f"srd-router:{rsvc['spec']['ports'][0]['port']}",
              f"{where}: the Job's --server {server!r} is not the router's Service")
        check(job["spec"]["template"]["spec"].get("restartPolicy") in ("OnFailure", "Never"),
              f"{where}: the Job's restartPolicy")


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else "deploy/k8s"
    kubectl = shutil.which("kubectl")
    if not kubectl:
        print("SKIP: no kubectl on PATH (it renders the manifests; no cluster is needed)")
        return 77
    for sub, shards in RENDERINGS.items():
        path = f"{root}/{sub}" if sub else root
        r = subprocess.run([kubectl, "kustomize", path], capture_output=True, text=True)
        if not check(r.returncode == 0, f"{path}: kubectl kustomize failed: {r.stderr.strip()}"):
            continue
        objects = [o for o in yaml.safe_load_all(r.stdout) if o]
        check_rendering(sub or "deploy/k8s", objects, shards)
        print(f"{path}: {len(objects)} objects, {shards} shard(s)")
    for f in failures:
        print("FAIL:", f)
    print(f"{len(failures)} failure(s)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
