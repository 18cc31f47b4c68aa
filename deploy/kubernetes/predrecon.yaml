# predrecon on Kubernetes (docs/deploy.md): the ground-station topology of
# deploy/haproxy/ for a cluster.
#
#   clients --> Service predrecon (port 50051) --> the affinity proxy (HAProxy)
#                 Plan    --> planner replicas (Deployment predrecon-planner, CPU, autoscaled),
#                             each drone to the same replica (x-drone-id hash)
#                 Predict --> the SPM (Deployment predrecon-spm, one GPU per pod)
#
# The planner pods are found through their headless Service's DNS
# (server-template); consistent hashing moves only the drones of a replica
# that comes or goes. Probes are Kubernetes' native gRPC probes
# (grpc.health.v1, one service each). Images: predrecon:latest is built from
# deploy/Dockerfile; the proxy runs Debian's haproxy image of the same base.
# Checked offline by tests/deploy/kubernetes_manifest_test.py (ctest
# kubernetes_manifest): every object's required fields, selectors that match
# their pods, the HPA's target, probes on every server, and the proxy's
# config accepted by `haproxy -c`.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: predrecon-planner
  labels: {app: predrecon, component: planner}
spec:
  replicas: 2
  selector:
    matchLabels: {app: predrecon, component: planner}
  template:
    metadata:
      labels: {app: predrecon, component: planner}
    spec:
      terminationGracePeriodSeconds: 20   # > --grace_period_s
      containers:
        - name: planner
          image: predrecon:latest
          args: ["--listen=0.0.0.0:50051", "--services=planner", "--grace_period_s=10",
                 "--metrics_listen=0.0.0.0:9090", "--planner_cache_drones=16",
                 "--max_inflight_plan=2", "--max_queue_per_service=16"]
          ports:
            - {name: grpc, containerPort: 50051}
            - {name: metrics, containerPort: 9090}
          readinessProbe:
            grpc: {port: 50051, service: predrecon.v1.Planner}
            periodSeconds: 5
          livenessProbe:
            grpc: {port: 50051}
            periodSeconds: 10
            failureThreshold: 3
          resources:
            # docs/deploy.md: a planner core holds about 4 drones at the mission's cadence;
            # each drone in the cache costs its map and ESDF.
            requests: {cpu: "2", memory: 2Gi}
            limits: {memory: 6Gi}
---
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: predrecon-planner
spec:
  scaleTargetRef: {apiVersion: apps/v1, kind: Deployment, name: predrecon-planner}
  minReplicas: 2
  maxReplicas: 16
  metrics:
    - type: Resource
      resource:
        name: cpu
        target: {type: Utilization, averageUtilization: 70}
  behavior:
    scaleDown:
      # A replica that goes moves its drones to others, whose caches miss once:
      # scale down slowly.
      stabilizationWindowSeconds: 600
---
apiVersion: v1
kind: Service
metadata:
  name: predrecon-planner
spec:
  clusterIP: None        # headless: the proxy resolves every ready planner pod
  selector: {app: predrecon, component: planner}
  ports:
    - {name: grpc, port: 50051, targetPort: grpc}
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: predrecon-spm
  labels: {app: predrecon, component: spm}
spec:
  replicas: 1
  selector:
    matchLabels: {app: predrecon, component: spm}
  template:
    metadata:
      labels: {app: predrecon, component: spm}
    spec:
      terminationGracePeriodSeconds: 20
      containers:
        - name: spm
          image: predrecon:latest
          args: ["--listen=0.0.0.0:50051", "--services=spm", "--grace_period_s=10", "--spm_device=cuda",
                 "--spm_weights=/usr/local/share/predrecon/models/spm.weights", "--spm_max_batch=8",
                 "--metrics_listen=0.0.0.0:9090"]
          env:
            - {name: OMP_WAIT_POLICY, value: PASSIVE}   # spinning OpenMP barriers slow the SPM (docs/spm.md)
          ports:
            - {name: grpc, containerPort: 50051}
            - {name: metrics, containerPort: 9090}
          readinessProbe:
            grpc: {port: 50051, service: predrecon.v1.SurfacePrediction}
            periodSeconds: 5
          livenessProbe:
            grpc: {port: 50051}
            periodSeconds: 10
            failureThreshold: 3
          resources:
            requests: {cpu: "2", memory: 4Gi}
            limits: {memory: 8Gi, nvidia.com/gpu: 1}
---
apiVersion: v1
kind: Service
metadata:
  name: predrecon-spm
spec:
  selector: {app: predrecon, component: spm}
  ports:
    - {name: grpc, port: 50051, targetPort: grpc}
---
apiVersion: v1
kind: ConfigMap
metadata:
  name: predrecon-proxy
data:
  # deploy/haproxy/predrecon.cfg with the planners found by DNS instead of
  # two fixed addresses.
  haproxy.cfg: |
    global
        maxconn 4096
    resolvers kube
        parse-resolv-conf
        hold valid 10s
    defaults
        mode http
        timeout connect 5s
        timeout client 300s
        timeout server 300s
    frontend predrecon
        bind :50051 proto h2
        use_backend spm if { path_beg /predrecon.v1.SurfacePrediction/ }
        default_backend planners
    backend planners
        balance hdr(x-drone-id)
        hash-type consistent
        server-template planner 16 predrecon-planner.default.svc.cluster.local:50051 proto h2 check inter 2s resolvers kube init-addr none
    backend spm
        server spm1 predrecon-spm.default.svc.cluster.local:50051 proto h2 check inter 2s resolvers kube init-addr none
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: predrecon-proxy
  labels: {app: predrecon, component: proxy}
spec:
  replicas: 2
  selector:
    matchLabels: {app: predrecon, component: proxy}
  template:
    metadata:
      labels: {app: predrecon, component: proxy}
    spec:
      containers:
        - name: haproxy
          image: haproxy:2.6
          args: ["-f", "/usr/local/etc/haproxy/haproxy.cfg"]
          ports:
            - {name: grpc, containerPort: 50051}
          readinessProbe:
            tcpSocket: {port: 50051}
            periodSeconds: 5
          livenessProbe:
            tcpSocket: {port: 50051}
            periodSeconds: 10
          volumeMounts:
            - {name: config, mountPath: /usr/local/etc/haproxy}
          resources:
            requests: {cpu: "500m", memory: 128Mi}
            limits: {memory: 512Mi}
      volumes:
        - name: config
          configMap: {name: predrecon-proxy}
---
apiVersion: v1
kind: Service
metadata:
  name: predrecon
spec:
  selector: {app: predrecon, component: proxy}
  ports:
    - {name: grpc, port: 50051, targetPort: grpc}
