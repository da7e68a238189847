# Prometheus for neuroposed replicas, with the alert rules beside this file. The alert rules
# and the Grafana dashboard expect the job name "neuroposed".
#
# In Kubernetes: every pod behind the headless Service of deploy/k8s, found by DNS (Debian's
# Prometheus is built without kubernetes_sd; a Prometheus that has it can use the pods'
# prometheus.io/* annotations instead). For replicas on hosts (systemd,
# deploy/local/cluster.sh), replace dns_sd_configs by
#   static_configs: [{targets: ["HOST:9464", ...]}]
global:
  scrape_interval: 15s
  evaluation_interval: 15s
rule_files:
  - neuropose-rules.yml
scrape_configs:
  - job_name: neuroposed
    dns_sd_configs:
      - names: [neuroposed-headless.neuropose.svc.cluster.local]
        type: A
        port: 9464
        refresh_interval: 30s
