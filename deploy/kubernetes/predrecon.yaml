# Stateless replicas of predrecon-server behind a headless Service: clients
# use dns:///predrecon.<namespace>.svc.cluster.local:50051 with gRPC's
# round_robin policy, so calls spread over replicas. Probes use Kubernetes'
# native gRPC probe (grpc.health.v1), one per service.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: predrecon
spec:
  replicas: 2
  selector:
    matchLabels: {app: predrecon}
  template:
    metadata:
      labels: {app: predrecon}
    spec:
      terminationGracePeriodSeconds: 20   # > --grace_period_s
      containers:
        - name: server
          image: predrecon:latest          # built from deploy/Dockerfile
          args: ["--listen=0.0.0.0:50051", "--services=spm,planner", "--grace_period_s=10",
                 "--spm_weights=/usr/local/share/predrecon/models/spm.weights"]
          env:
            - {name: OMP_WAIT_POLICY, value: PASSIVE}   # spinning OpenMP barriers slow the SPM (docs/spm.md)
          ports:
            - {name: grpc, containerPort: 50051}
          readinessProbe:
            grpc: {port: 50051, service: predrecon.v1.Planner}
            periodSeconds: 5
          livenessProbe:
            grpc: {port: 50051}
            periodSeconds: 10
            failureThreshold: 3
          resources:
            requests: {cpu: "2", memory: 2Gi}
            limits: {memory: 8Gi}
---
apiVersion: v1
kind: Service
metadata:
  name: predrecon
spec:
  clusterIP: None        # headless: DNS returns every ready pod for client-side balancing
  selector: {app: predrecon}
  ports:
    - {name: grpc, port: 50051, targetPort: grpc}
