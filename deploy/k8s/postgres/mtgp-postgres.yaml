# mtgp scaled out on Kubernetes: PostgreSQL as a StatefulSet with a PersistentVolumeClaim, a
# `serve` Deployment of 2 replicas behind one Service, a `worker` Deployment that a
# HorizontalPodAutoscaler grows with CPU, and the database URL in a Secret (README, "Scale out").
#   kubectl apply -f deploy/k8s/postgres/mtgp-postgres.yaml
# Change the password in both Secrets before applying. Changes need a `write` token (reads,
# predictions and probes stay open); make one with
#   kubectl exec deploy/mtgp-serve -- mtgp token create --scope write --name admin
# With a managed PostgreSQL (or a CloudNativePG `Cluster`), drop the first four objects and put
# its URL in the `mtgp-database` Secret.
apiVersion: v1
kind: Secret
metadata:
  name: mtgp-postgres
  labels: {app: mtgp-postgres}
type: Opaque
stringData:
  POSTGRES_USER: mtgp
  POSTGRES_PASSWORD: change-me
  POSTGRES_DB: mtgp
---
apiVersion: v1
kind: Service
metadata:
  name: mtgp-postgres
  labels: {app: mtgp-postgres}
spec:
  clusterIP: None
  selector: {app: mtgp-postgres}
  ports:
    - name: postgres
      port: 5432
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: mtgp-postgres
  labels: {app: mtgp-postgres}
spec:
  serviceName: mtgp-postgres
  replicas: 1
  selector:
    matchLabels: {app: mtgp-postgres}
  template:
    metadata:
      labels: {app: mtgp-postgres}
    spec:
      containers:
        - name: postgres
          image: postgres:16
          envFrom:
            - secretRef: {name: mtgp-postgres}
          env:
            - {name: PGDATA, value: /var/lib/postgresql/data/pgdata}
          ports:
            - {name: postgres, containerPort: 5432}
          volumeMounts:
            - {name: data, mountPath: /var/lib/postgresql/data}
          readinessProbe:
            exec:
              command: ["sh", "-c", "pg_isready -U \"$POSTGRES_USER\" -d \"$POSTGRES_DB\""]
            periodSeconds: 5
          resources:
            requests: {cpu: 500m, memory: 512Mi}
  volumeClaimTemplates:
    - metadata:
        name: data
      spec:
        accessModes: [ReadWriteOnce]
        resources:
          requests:
            storage: 10Gi
---
apiVersion: v1
kind: Secret
metadata:
  name: mtgp-database
  labels: {app: mtgp}
type: Opaque
stringData:
  MTGP_DATABASE_URL: postgres://mtgp:change-me@mtgp-postgres:5432/mtgp
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: mtgp-serve
  labels: {app: mtgp, role: serve}
spec:
  replicas: 2
  selector:
    matchLabels: {app: mtgp, role: serve}
  template:
    metadata:
      labels: {app: mtgp, role: serve}
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
      terminationGracePeriodSeconds: 30
      containers:
        - name: serve
          image: mtgp:latest
          imagePullPolicy: IfNotPresent
          # The replicas train nothing: the worker Deployment does.
          args: ["serve", "--log-format", "json", "--workers", "0"]
          ports:
            - {name: http, containerPort: 8080}
          envFrom:
            - secretRef: {name: mtgp-database}
          env:
            - {name: MTGP_ADDR, value: "0.0.0.0:8080"}
            # writes | required; `off` is refused on 0.0.0.0 (see README, "Authentication").
            - {name: MTGP_AUTH, value: writes}
            - {name: RUST_LOG, value: info}
          resources:
            requests: {cpu: "1", memory: 512Mi}
            limits: {cpu: "2", memory: 4Gi}
          # /healthz answers while the process runs, /readyz only while the database answers:
          # a replica cut off from the database leaves the Service without being restarted.
          livenessProbe:
            httpGet: {path: /healthz, port: http}
            initialDelaySeconds: 5
            periodSeconds: 10
          readinessProbe:
            httpGet: {path: /readyz, port: http}
            initialDelaySeconds: 2
            periodSeconds: 5
---
apiVersion: v1
kind: Service
metadata:
  name: mtgp
  labels: {app: mtgp}
spec:
  selector: {app: mtgp, role: serve}
  ports:
    - name: http
      port: 80
      targetPort: http
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: mtgp-worker
  labels: {app: mtgp, role: worker}
spec:
  replicas: 1
  selector:
    matchLabels: {app: mtgp, role: worker}
  template:
    metadata:
      labels: {app: mtgp, role: worker}
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
      # SIGTERM hands running fits back to the queue; give them the time to notice.
      terminationGracePeriodSeconds: 30
      containers:
        - name: worker
          image: mtgp:latest
          imagePullPolicy: IfNotPresent
          args: ["worker", "--log-format", "json"]
          envFrom:
            - secretRef: {name: mtgp-database}
          env:
            - {name: MTGP_WORKERS, value: "2"}
            - {name: RUST_LOG, value: info}
          resources:
            requests: {cpu: "2", memory: 1Gi}
            limits: {cpu: "2", memory: 8Gi}
---
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: mtgp-worker
  labels: {app: mtgp, role: worker}
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: mtgp-worker
  minReplicas: 1
  maxReplicas: 8
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    # A fit runs for seconds to minutes: scale down slowly so running fits are not cut short.
    scaleDown:
      stabilizationWindowSeconds: 300
