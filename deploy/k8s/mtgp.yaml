# mtgp on Kubernetes, single replica with SQLite on a PersistentVolumeClaim.
# SQLite allows one writer process, so the Deployment uses the Recreate strategy and one replica;
# several replicas need the PostgreSQL backend (README, "Separate workers").
#   kubectl apply -f deploy/k8s/mtgp.yaml
# Changes need a `write` token (reads, predictions and the probes stay open); make one with
#   kubectl exec deploy/mtgp -- mtgp token create --scope write --name admin
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: mtgp-data
  labels: {app: mtgp}
spec:
  accessModes: [ReadWriteOnce]
  resources:
    requests:
      storage: 2Gi
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: mtgp
  labels: {app: mtgp}
spec:
  replicas: 1
  strategy:
    type: Recreate
  selector:
    matchLabels: {app: mtgp}
  template:
    metadata:
      labels: {app: mtgp}
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      terminationGracePeriodSeconds: 30
      containers:
        - name: mtgp
          image: mtgp:latest
          imagePullPolicy: IfNotPresent
          args: ["serve", "--log-format", "json"]
          ports:
            - name: http
              containerPort: 8080
          env:
            - {name: MTGP_ADDR, value: "0.0.0.0:8080"}
            - {name: MTGP_DATABASE_URL, value: "sqlite:///data/mtgp.db"}
            - {name: MTGP_WORKERS, value: "2"}
            # writes | required; `off` is refused on 0.0.0.0 (see README, "Authentication").
            - {name: MTGP_AUTH, value: writes}
            - {name: RUST_LOG, value: info}
          volumeMounts:
            - {name: data, mountPath: /data}
          resources:
            requests: {cpu: "1", memory: 512Mi}
            limits: {cpu: "2", memory: 4Gi}
          livenessProbe:
            httpGet: {path: /healthz, port: http}
            initialDelaySeconds: 5
            periodSeconds: 10
          readinessProbe:
            httpGet: {path: /readyz, port: http}
            initialDelaySeconds: 2
            periodSeconds: 5
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: mtgp-data
---
apiVersion: v1
kind: Service
metadata:
  name: mtgp
  labels: {app: mtgp}
spec:
  selector: {app: mtgp}
  ports:
    - name: http
      port: 80
      targetPort: http
