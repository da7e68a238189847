# The neuroposed replicas. Shutdown, in order: the pod leaves the Services' endpoints while the
# preStop hook sleeps (so balancers stop sending new calls before anything closes); then SIGTERM:
# health goes NOT_SERVING, the gRPC listener closes, accepted work finishes within the config's
# drain_deadline_ms (10 s), the daemon exits 0. terminationGracePeriodSeconds covers all of it:
# 5 s preStop + 10 s drain + 15 s margin (gRPC cancels calls still open 2 s after the drain
# deadline) = 30 s, after which the kubelet sends SIGKILL.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: neuroposed
  labels:
    app.kubernetes.io/name: neuroposed
    app.kubernetes.io/instance: neuroposed
    app.kubernetes.io/component: pose-server
    app.kubernetes.io/part-of: neuropose
    app.kubernetes.io/version: "0.1.0"
    app.kubernetes.io/managed-by: kustomize
spec:
  replicas: 2
  revisionHistoryLimit: 5
  minReadySeconds: 5
  selector:
    matchLabels:
      app.kubernetes.io/name: neuroposed
      app.kubernetes.io/instance: neuroposed
  strategy:
    type: RollingUpdate
    rollingUpdate:
      # Start the new pod first; never drop below the replica count during a rollout.
      maxSurge: 1
      maxUnavailable: 0
  template:
    metadata:
      labels:
        app.kubernetes.io/name: neuroposed
        app.kubernetes.io/instance: neuroposed
        app.kubernetes.io/component: pose-server
        app.kubernetes.io/part-of: neuropose
        app.kubernetes.io/version: "0.1.0"
        app.kubernetes.io/managed-by: kustomize
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
        prometheus.io/path: /metrics
    spec:
      terminationGracePeriodSeconds: 30
      automountServiceAccountToken: false
      enableServiceLinks: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 65532
        runAsGroup: 65532
        fsGroup: 65532
        seccompProfile:
          type: RuntimeDefault
      # Replicas on different nodes (and zones, where there are any), so one node's loss takes
      # one replica. ScheduleAnyway: a one-node dev cluster still runs them all.
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: neuroposed
              app.kubernetes.io/instance: neuroposed
        - maxSkew: 1
          topologyKey: topology.kubernetes.io/zone
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: neuroposed
              app.kubernetes.io/instance: neuroposed
      containers:
        - name: neuroposed
          image: neuropose/neuroposed:0.1.0
          imagePullPolicy: IfNotPresent
          command:
            - /usr/bin/neuroposed
          args:
            - --config
            - /etc/neuroposed/config/neuroposed.json
          ports:
            - name: grpc
              containerPort: 50051
              protocol: TCP
            - name: metrics
              containerPort: 9464
              protocol: TCP
            - name: health
              containerPort: 50052
              protocol: TCP
          # grpc.health.v1.Health on the daemon's plaintext health endpoint (health_listen):
          # the kubelet's grpc probe cannot speak TLS, and production serves TLS on 50051. Startup allows 60 s to come up; then
          # readiness takes a pod out of the endpoints within ~10 s of NOT_SERVING, and liveness
          # restarts one that stopped answering for ~30 s.
          startupProbe:
            grpc:
              port: 50052
              service: neuropose.v1.PoseService
            periodSeconds: 2
            timeoutSeconds: 2
            failureThreshold: 30
          readinessProbe:
            grpc:
              port: 50052
              service: neuropose.v1.PoseService
            periodSeconds: 5
            timeoutSeconds: 2
            failureThreshold: 2
          livenessProbe:
            grpc:
              port: 50052
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          lifecycle:
            preStop:
              exec:
                command:
                  - /bin/sleep
                  - "5"
          # Each cpu worker is one busy core during a solve (2 workers), the emulated Loihi 2
          # chip and EPnP one more each at peak; memory use is ~100 MiB.
          resources:
            requests:
              cpu: "2"
              memory: 128Mi
            limits:
              cpu: "4"
              memory: 256Mi
          securityContext:
            allowPrivilegeEscalation: false
            privileged: false
            readOnlyRootFilesystem: true
            runAsNonRoot: true
            capabilities:
              drop:
                - ALL
            seccompProfile:
              type: RuntimeDefault
          volumeMounts:
            - name: config
              mountPath: /etc/neuroposed/config
              readOnly: true
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: config
          configMap:
            name: neuroposed-config
        # The root file system is read-only; a small scratch /tmp for whatever needs one.
        - name: tmp
          emptyDir:
            medium: Memory
            sizeLimit: 16Mi
