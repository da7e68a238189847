# Alert rules for neuroposed replicas; the scrape job must be named "neuroposed"
# (deploy/prometheus/prometheus.yml). Unit tests: neuropose-rules.test.yml (promtool test rules).
groups:
  - name: neuropose
    rules:
      - alert: NeuroposeQueueSaturated
        # Above 80% of queue.max_queued, new calls are close to RESOURCE_EXHAUSTED.
        expr: |
          sum by (job, instance) (neuropose_queue_depth{job="neuroposed"})
            / on (job, instance) max by (job, instance) (neuropose_queue_limit{job="neuroposed"})
            > 0.8
        for: 2m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.instance }}: access queue {{ $value | humanizePercentage }} full"
          description: >-
            Jobs wait faster than the backends finish them; soon calls are refused with
            RESOURCE_EXHAUSTED. Add workers or chips, or replicas.

      - alert: NeuroposeErrorRatioHigh
        # Server-side failures only; INVALID_ARGUMENT and auth errors are the caller's.
        expr: |
          sum by (job) (rate(neuropose_requests_total{job="neuroposed",code=~"INTERNAL|UNAVAILABLE|RESOURCE_EXHAUSTED|DEADLINE_EXCEEDED|UNKNOWN|DATA_LOSS"}[5m]))
            / sum by (job) (rate(neuropose_requests_total{job="neuroposed"}[5m]))
            > 0.05
        for: 5m
        labels:
          severity: critical
        annotations:
          summary: "neuroposed: {{ $value | humanizePercentage }} of requests fail"
          description: >-
            More than 5% of calls and stream frames end with a server-side status for 5 minutes.
            The dashboard's 'Request rate by backend and status' says which backend and code.

      - alert: NeuroposeReplicaDown
        expr: up{job="neuroposed"} == 0
        for: 1m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.instance }} does not answer its metrics scrape"
          description: The replica is down or unreachable; the balancer sends its calls elsewhere.

      - alert: NeuroposeBackendDown
        # Every replica that has this backend reports it takes no new work.
        expr: max by (job, backend) (neuropose_backend_up{job="neuroposed"}) == 0
        for: 2m
        labels:
          severity: critical
        annotations:
          summary: "no replica takes work for backend {{ $labels.backend }}"
          description: >-
            Calls naming {{ $labels.backend }} fail with UNAVAILABLE (or fall back to cpu when
            they allow it).

      - alert: NeuroposeDrainStuck
        # A drain ends by itself at drain_deadline_ms (10 s by default) plus a 2 s grace.
        expr: neuropose_draining{job="neuroposed"} == 1
        for: 2m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.instance }} has been draining for over 2 minutes"
          description: >-
            The daemon should have stopped at its drain deadline; something holds it. Kill it
            (SIGKILL): the calls it still holds fail UNAVAILABLE and clients retry.
