#!/usr/bin/env python3
"""ctest kubernetes_manifest: deploy/kubernetes/predrecon.yaml checked offline.

There is no cluster here (and kubectl's client-side dry run needs one for its
schemas), so this checks what a wrong manifest would get wrong: every object's
required fields for its kind, Deployment selectors that match their pod
labels, Services that select pods of some Deployment and target a port those
pods name, the HPA's target Deployment, gRPC probes (readiness for the pod's
own service, liveness) on every predrecon-server container, the SPM's GPU
request, the flags predrecon-server is given (each one it knows: read from its
--help), and the proxy's HAProxy config (`haproxy -c`, when haproxy is
installed). Exit 0 when all hold, 1 with the list of problems, 77 (skip)
without PyYAML.

  kubernetes_manifest_test.py MANIFEST SERVER_BIN
"""

import os
import re
import subprocess
import sys
import tempfile

try:
    import yaml
except ImportError:
    print("SKIP: no PyYAML (apt-get install python3-yaml)")
    sys.exit(77)

REQUIRED = {
    ("apps/v1", "Deployment"): ["metadata.name", "spec.selector.matchLabels", "spec.template.metadata.labels",
                                "spec.template.spec.containers"],
    ("v1", "Service"): ["metadata.name", "spec.selector", "spec.ports"],
    ("autoscaling/v2", "HorizontalPodAutoscaler"): ["metadata.name", "spec.scaleTargetRef", "spec.minReplicas",
                                                    "spec.maxReplicas", "spec.metrics"],
    ("v1", "ConfigMap"): ["metadata.name", "data"],
}


def get(obj, path):
    for key in path.split("."):
        if not isinstance(obj, dict) or key not in obj:
            return None
        obj = obj[key]
    return obj


def main(manifest, server_bin):
    problems = []
    docs = [d for d in yaml.safe_load_all(open(manifest)) if d]
    by_kind = {}
    for d in docs:
        key = (d.get("apiVersion"), d.get("kind"))
        name = get(d, "metadata.name") or "?"
        if key not in REQUIRED:
            problems.append("%s/%s: unexpected apiVersion/kind %s" % (key[1], name, key))
            continue
        for path in REQUIRED[key]:
            if get(d, path) in (None, [], {}):
                problems.append("%s/%s: missing %s" % (key[1], name, path))
        by_kind.setdefault(key[1], {})[name] = d

    # The flags predrecon-server knows, from its own --help.
    help_text = subprocess.run([server_bin, "--help"], capture_output=True, text=True, timeout=60).stdout
    known_flags = set(re.findall(r"--([a-z_0-9]+)", help_text))
    if not known_flags:
        problems.append("could not read predrecon-server's flags from --help")

    deployments = by_kind.get("Deployment", {})
    for name, d in deployments.items():
        selector = get(d, "spec.selector.matchLabels") or {}
        labels = get(d, "spec.template.metadata.labels") or {}
        if any(labels.get(k) != v for k, v in selector.items()):
            problems.append("Deployment/%s: selector %s does not match its pod labels %s" % (name, selector, labels))
        for c in get(d, "spec.template.spec.containers") or []:
            if not c.get("image"):
                problems.append("Deployment/%s: container %s has no image" % (name, c.get("name")))
            if not c.get("readinessProbe") or not c.get("livenessProbe"):
                problems.append("Deployment/%s: container %s lacks a readiness or liveness probe" % (name, c.get("name")))
            resources = c.get("resources") or {}
            if not get(resources, "requests.cpu") or not get(resources, "limits.memory"):
                problems.append("Deployment/%s: container %s without a CPU request and a memory limit" % (name, c.get("name")))
            if c.get("image", "").startswith("predrecon"):
                args = c.get("args") or []
                for a in args:
                    flag = a[2:].split("=", 1)[0] if a.startswith("--") else None
                    if flag and known_flags and flag not in known_flags:
                        problems.append("Deployment/%s: predrecon-server has no flag --%s" % (name, flag))
                services = next((a.split("=", 1)[1] for a in args if a.startswith("--services=")), "")
                want = {"planner": "predrecon.v1.Planner", "spm": "predrecon.v1.SurfacePrediction"}
                ready = get(c, "readinessProbe.grpc.service")
                if services not in want or ready != want[services]:
                    problems.append("Deployment/%s: readiness probe %s for --services=%s" % (name, ready, services))
                if get(c, "livenessProbe.grpc") is None:
                    problems.append("Deployment/%s: liveness is not a gRPC probe" % name)
                if services == "spm" and not get(resources, "limits").get("nvidia.com/gpu"):
                    problems.append("Deployment/%s: the SPM asks for no GPU" % name)

    for name, s in by_kind.get("Service", {}).items():
        selector = get(s, "spec.selector") or {}
        pods = [d for d in deployments.values()
                if all((get(d, "spec.template.metadata.labels") or {}).get(k) == v for k, v in selector.items())]
        if not pods:
            problems.append("Service/%s: selects no Deployment's pods (%s)" % (name, selector))
            continue
        port_names = {p.get("name") for d in pods for c in get(d, "spec.template.spec.containers") or []
                      for p in c.get("ports") or []}
        for p in get(s, "spec.ports") or []:
            if p.get("targetPort") not in port_names:
                problems.append("Service/%s: targetPort %s is no port of its pods" % (name, p.get("targetPort")))

    for name, h in by_kind.get("HorizontalPodAutoscaler", {}).items():
        target = get(h, "spec.scaleTargetRef.name")
        if target not in deployments:
            problems.append("HorizontalPodAutoscaler/%s: targets %s, no such Deployment" % (name, target))
        if not 1 <= (get(h, "spec.minReplicas") or 0) <= (get(h, "spec.maxReplicas") or 0):
            problems.append("HorizontalPodAutoscaler/%s: replicas out of order" % name)

    configs = by_kind.get("ConfigMap", {})
    proxy_cfg = get(configs.get("predrecon-proxy", {}), "data")
    if not proxy_cfg or "haproxy.cfg" not in proxy_cfg:
        problems.append("ConfigMap/predrecon-proxy: no haproxy.cfg")
    else:
        cfg = proxy_cfg["haproxy.cfg"]
        if "balance hdr(x-drone-id)" not in cfg or "hash-type consistent" not in cfg:
            problems.append("ConfigMap/predrecon-proxy: the planners are not balanced by a consistent x-drone-id hash")
        haproxy = next((p for p in ("/usr/sbin/haproxy", "/usr/bin/haproxy") if os.access(p, os.X_OK)), None)
        if haproxy:
            with tempfile.NamedTemporaryFile("w", suffix=".cfg", delete=False) as f:
                f.write(cfg)
            r = subprocess.run([haproxy, "-c", "-f", f.name], capture_output=True, text=True, timeout=60)
            os.unlink(f.name)
            if r.returncode != 0:
                problems.append("ConfigMap/predrecon-proxy: haproxy -c: %s" % (r.stdout + r.stderr).strip()[-300:])
        else:
            print("note: no haproxy here; the proxy config is not checked with haproxy -c")

    if problems:
        print("FAIL:\n  " + "\n  ".join(problems))
        return 1
    print("ok: %d objects (%s)" % (len(docs), ", ".join("%s/%s" % (k, n) for k, v in by_kind.items() for n in v)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
