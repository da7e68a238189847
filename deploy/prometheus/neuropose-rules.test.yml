# promtool test rules deploy/prometheus/neuropose-rules.test.yml
rule_files:
  - neuropose-rules.yml
evaluation_interval: 30s
tests:
  - name: queue saturated after 2 minutes above 80%, not before, not at 50%
    interval: 30s
    input_series:
      - series: 'neuropose_queue_depth{job="neuroposed",instance="a:9464",backend="loihi2"}'
        values: '100 210x10'
      - series: 'neuropose_queue_depth{job="neuroposed",instance="a:9464",backend="any"}'
        values: '0x10'
      - series: 'neuropose_queue_limit{job="neuroposed",instance="a:9464"}'
        values: '256x10'
      - series: 'neuropose_queue_depth{job="neuroposed",instance="b:9464",backend="cpu"}'
        values: '128x10'
      - series: 'neuropose_queue_limit{job="neuroposed",instance="b:9464"}'
        values: '256x10'
    alert_rule_test:
      - eval_time: 1m
        alertname: NeuroposeQueueSaturated
        exp_alerts: []
      - eval_time: 3m
        alertname: NeuroposeQueueSaturated
        exp_alerts:
          - exp_labels: {severity: warning, job: neuroposed, instance: "a:9464"}
            exp_annotations:
              summary: "a:9464: access queue 82.03% full"
              description: >-
                Jobs wait faster than the backends finish them; soon calls are refused with
                RESOURCE_EXHAUSTED. Add workers or chips, or replicas.

  - name: server errors above 5% fire; client errors do not count
    interval: 1m
    input_series:
      # 100 requests a minute: 10 UNAVAILABLE (10%), 30 INVALID_ARGUMENT (the callers' fault).
      - series: 'neuropose_requests_total{job="neuroposed",instance="a:9464",rpc="SolvePnP",backend="cpu",code="OK"}'
        values: '0+60x15'
      - series: 'neuropose_requests_total{job="neuroposed",instance="a:9464",rpc="SolvePnP",backend="none",code="UNAVAILABLE"}'
        values: '0+10x15'
      - series: 'neuropose_requests_total{job="neuroposed",instance="a:9464",rpc="SolvePnP",backend="none",code="INVALID_ARGUMENT"}'
        values: '0+30x15'
    alert_rule_test:
      - eval_time: 4m
        alertname: NeuroposeErrorRatioHigh
        exp_alerts: []
      - eval_time: 12m
        alertname: NeuroposeErrorRatioHigh
        exp_alerts:
          - exp_labels: {severity: critical, job: neuroposed}
            exp_annotations:
              summary: "neuroposed: 10% of requests fail"
              description: >-
                More than 5% of calls and stream frames end with a server-side status for 5
                minutes. The dashboard's 'Request rate by backend and status' says which
                backend and code.

  - name: only client errors do not fire
    interval: 1m
    input_series:
      - series: 'neuropose_requests_total{job="neuroposed",instance="a:9464",rpc="SolvePnP",backend="cpu",code="OK"}'
        values: '0+10x15'
      - series: 'neuropose_requests_total{job="neuroposed",instance="a:9464",rpc="SolvePnP",backend="none",code="UNAUTHENTICATED"}'
        values: '0+90x15'
    alert_rule_test:
      - eval_time: 15m
        alertname: NeuroposeErrorRatioHigh
        exp_alerts: []

  - name: a replica down, a backend down everywhere, a drain stuck
    interval: 30s
    input_series:
      - series: 'up{job="neuroposed",instance="a:9464"}'
        values: '1 1 0x6'
      - series: 'up{job="neuroposed",instance="b:9464"}'
        values: '1x7'
      # loihi2 stops on both replicas; cpu stops only on b.
      - series: 'neuropose_backend_up{job="neuroposed",instance="a:9464",backend="loihi2"}'
        values: '0x7'
      - series: 'neuropose_backend_up{job="neuroposed",instance="b:9464",backend="loihi2"}'
        values: '0x7'
      - series: 'neuropose_backend_up{job="neuroposed",instance="a:9464",backend="cpu"}'
        values: '1x7'
      - series: 'neuropose_backend_up{job="neuroposed",instance="b:9464",backend="cpu"}'
        values: '0x7'
      # b drains normally (12 s, one sample); a is stuck draining.
      - series: 'neuropose_draining{job="neuroposed",instance="b:9464"}'
        values: '0 1 0x5'
      - series: 'neuropose_draining{job="neuroposed",instance="a:9464"}'
        values: '1x7'
    alert_rule_test:
      - eval_time: 3m
        alertname: NeuroposeReplicaDown
        exp_alerts:
          - exp_labels: {severity: warning, job: neuroposed, instance: "a:9464"}
            exp_annotations:
              summary: "a:9464 does not answer its metrics scrape"
              description: The replica is down or unreachable; the balancer sends its calls elsewhere.
      - eval_time: 3m
        alertname: NeuroposeBackendDown
        exp_alerts:
          - exp_labels: {severity: critical, job: neuroposed, backend: loihi2}
            exp_annotations:
              summary: "no replica takes work for backend loihi2"
              description: >-
                Calls naming loihi2 fail with UNAVAILABLE (or fall back to cpu when they allow
                it).
      - eval_time: 3m
        alertname: NeuroposeDrainStuck
        exp_alerts:
          - exp_labels: {severity: warning, job: neuroposed, instance: "a:9464"}
            exp_annotations:
              summary: "a:9464 has been draining for over 2 minutes"
              description: >-
                The daemon should have stopped at its drain deadline; something holds it. Kill
                it (SIGKILL): the calls it still holds fail UNAVAILABLE and clients retry.
