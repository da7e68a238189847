#!/usr/bin/env node
// Checks what the schemas cannot: that a rendered neuroposed deployment (the output of
// `kubectl kustomize deploy/k8s/...`) hangs together.
//
//   node invariants.mjs FILE [--tls|--no-tls] [--min-replicas N]
//
//   --tls            the config must turn on TLS and auth.tokens_file, read from a Secret mounted
//                    read-only (production); --no-tls (the default): neither may be on
//   --min-replicas N the Deployment must ask for at least N replicas (default 2)
//
// Prints "ok   invariants ..." and exits 0, or prints one "FAIL invariant: ..." line per broken
// invariant and exits 1 (2 for unusable input). Packages as for validate.mjs (NODE_MODULES_DIR).

import fs from "node:fs";
import path from "node:path";
import { createRequire } from "node:module";
import { fileURLToPath } from "node:url";

const here = path.dirname(fileURLToPath(import.meta.url));
const nodeModules = path.resolve(process.env.NODE_MODULES_DIR || path.join(here, "node_modules"));
const YAML = createRequire(path.join(path.dirname(nodeModules), "invariants.cjs"))("yaml");

const GRPC_PORT = 50051;
const HEALTH_PORT = 50052;
const METRICS_PORT = 9464;
const MARGIN_SECONDS = 5; // grace period left after preStop + drain, for exit and SIGKILL slack
const DEFAULT_DRAIN_MS = 10000; // the daemon's default drain_deadline_ms

function usage() {
  console.error("usage: node invariants.mjs FILE [--tls|--no-tls] [--min-replicas N]");
  process.exit(2);
}
const args = process.argv.slice(2);
let file;
let tls = false;
let minReplicas = 2;
for (let i = 0; i < args.length; ++i) {
  if (args[i] === "--tls") tls = true;
  else if (args[i] === "--no-tls") tls = false;
  else if (args[i] === "--min-replicas" && i + 1 < args.length) minReplicas = Number(args[++i]);
  else if (file === undefined && !args[i].startsWith("--")) file = args[i];
  else usage();
}
if (file === undefined || !Number.isInteger(minReplicas)) usage();

const docs = YAML.parseAllDocuments(fs.readFileSync(file, "utf8"), { version: "1.1" })
  .map((doc) => doc.toJS())
  .filter((doc) => doc !== null && doc !== undefined);

const failures = [];
function check(condition, message) {
  if (!condition) failures.push(message);
  return Boolean(condition);
}
const ofKind = (kind) => docs.filter((doc) => doc.kind === kind);
const labelsMatch = (selector, labels) =>
  Object.entries(selector || {}).every(([key, value]) => (labels || {})[key] === value);
const nameOf = (doc) => `${doc.kind}/${doc.metadata?.name}`;

function finish(summary) {
  if (failures.length > 0) {
    for (const failure of failures) console.error(`FAIL invariant: ${failure}`);
    console.error(`invariants.mjs: ${failures.length} invariant(s) broken in ${file}`);
    process.exit(1);
  }
  console.log(`ok   invariants: ${summary}`);
  process.exit(0);
}

// --- every object ---------------------------------------------------------------------------------

for (const doc of docs) {
  check(doc.metadata?.labels?.["app.kubernetes.io/name"] === "neuroposed",
    `${nameOf(doc)} lacks the label app.kubernetes.io/name: neuroposed`);
}

// --- the Deployment ---------------------------------------------------------------------------------

const deployments = ofKind("Deployment");
if (!check(deployments.length === 1, `expected one Deployment, found ${deployments.length}`)) finish();
const deployment = deployments[0];
const spec = deployment.spec || {};
const pod = spec.template?.spec || {};
const podLabels = spec.template?.metadata?.labels || {};
const annotations = spec.template?.metadata?.annotations || {};

check(Number.isInteger(spec.replicas) && spec.replicas >= minReplicas,
  `Deployment replicas is ${spec.replicas}, expected >= ${minReplicas}`);
check(spec.selector?.matchLabels && Object.keys(spec.selector.matchLabels).length > 0 &&
    labelsMatch(spec.selector.matchLabels, podLabels),
  "Deployment selector.matchLabels is missing or does not match the pod template's labels");
check((pod.topologySpreadConstraints || []).some((c) => c.topologyKey === "kubernetes.io/hostname" &&
    labelsMatch(c.labelSelector?.matchLabels, podLabels) && c.labelSelector?.matchLabels) ||
    (pod.affinity?.podAntiAffinity !== undefined),
  "pods are not spread over nodes (no hostname topologySpreadConstraint selecting them, no podAntiAffinity)");

const container = (pod.containers || []).find((c) => c.name === "neuroposed");
if (!check(container, "no container named neuroposed")) finish();
check(container.image === "neuropose/neuroposed:0.1.0", `image is ${container.image}`);
check(container.imagePullPolicy === "IfNotPresent", `imagePullPolicy is ${container.imagePullPolicy}`);
const ports = container.ports || [];
check(ports.some((p) => p.containerPort === GRPC_PORT && p.name === "grpc"), `no containerPort ${GRPC_PORT} named grpc`);
check(ports.some((p) => p.containerPort === METRICS_PORT), `no containerPort ${METRICS_PORT}`);
for (const kind of ["requests", "limits"]) {
  for (const resource of ["cpu", "memory"]) {
    check(container.resources?.[kind]?.[resource] !== undefined, `container has no ${kind}.${resource}`);
  }
}

// Security context: container settings, or the pod's where Kubernetes inherits them.
const sc = container.securityContext || {};
const podSc = pod.securityContext || {};
check(sc.runAsNonRoot === true || (podSc.runAsNonRoot === true && sc.runAsNonRoot !== false), "not runAsNonRoot");
check(sc.readOnlyRootFilesystem === true, "root file system is not read-only");
check(sc.allowPrivilegeEscalation === false, "allowPrivilegeEscalation is not false");
check((sc.capabilities?.drop || []).includes("ALL"), "capabilities do not drop ALL");
check((sc.seccompProfile || podSc.seccompProfile)?.type === "RuntimeDefault", "seccompProfile is not RuntimeDefault");

// Prometheus scrape annotations.
check(annotations["prometheus.io/scrape"] === "true", "pod annotation prometheus.io/scrape is not \"true\"");
check(annotations["prometheus.io/port"] === String(METRICS_PORT), `pod annotation prometheus.io/port is not "${METRICS_PORT}"`);
check(annotations["prometheus.io/path"] === "/metrics", "pod annotation prometheus.io/path is not /metrics");

// --- the config: the file --config names, in the ConfigMap mounted there -----------------------------

const argv = [...(container.command || []), ...(container.args || [])];
const configFlag = argv.indexOf("--config");
const configPath = configFlag >= 0 ? argv[configFlag + 1] : undefined;
check(argv[0] === "/usr/bin/neuroposed", `container runs ${argv[0]}, not /usr/bin/neuroposed`);
let config;
if (check(configPath, "container is not started with --config FILE")) {
  const mount = (container.volumeMounts || []).find((m) => path.posix.dirname(configPath) === m.mountPath);
  const volume = mount && (pod.volumes || []).find((v) => v.name === mount.name);
  const configMap = volume?.configMap && ofKind("ConfigMap").find((c) => c.metadata.name === volume.configMap.name);
  const text = configMap?.data?.[path.posix.basename(configPath)];
  if (check(text !== undefined, `--config ${configPath} is not in a mounted ConfigMap of this output`)) {
    try {
      config = JSON.parse(text);
    } catch (error) {
      check(false, `ConfigMap ${configMap.metadata.name}: ${path.posix.basename(configPath)} is not JSON: ${error.message}`);
    }
  }
}
if (config) {
  check(config.listen === `0.0.0.0:${GRPC_PORT}`, `config listen is ${config.listen}, expected 0.0.0.0:${GRPC_PORT}`);
  check(config.metrics_listen === `0.0.0.0:${METRICS_PORT}`,
    `config metrics_listen is ${config.metrics_listen}, expected 0.0.0.0:${METRICS_PORT}`);
}
const drainSeconds = (config?.drain_deadline_ms ?? DEFAULT_DRAIN_MS) / 1000;

// --- probes: grpc on the plaintext health endpoint (the kubelet's grpc probe cannot speak TLS) ----------

const tlsOn = Boolean(config?.tls?.cert_file);
const healthPort = Number(String(config?.health_listen ?? "").split(":").pop());
check(config?.health_listen === `0.0.0.0:${HEALTH_PORT}`,
  `config health_listen is ${config?.health_listen}, expected 0.0.0.0:${HEALTH_PORT} (probes need plaintext)`);
for (const probe of ["readinessProbe", "livenessProbe", "startupProbe"]) {
  const p = container[probe];
  if (probe === "startupProbe" && p === undefined) continue;
  if (!check(p, `container has no ${probe}`)) continue;
  check(p.grpc?.port === healthPort && Object.keys(p).filter((k) => ["grpc", "tcpSocket", "httpGet", "exec"].includes(k)).length === 1,
    `${probe} is not a grpc probe on the health port ${healthPort}`);
}

// --- shutdown: grace >= preStop sleep + drain deadline + margin ----------------------------------------

const preStop = container.lifecycle?.preStop?.exec?.command || [];
const sleepSeconds = preStop[0] === "/bin/sleep" ? Number(preStop[1]) : NaN;
check(Number.isFinite(sleepSeconds) && sleepSeconds > 0, `preStop is not ["/bin/sleep", SECONDS]: ${JSON.stringify(preStop)}`);
const grace = pod.terminationGracePeriodSeconds;
const needed = sleepSeconds + drainSeconds + MARGIN_SECONDS;
check(Number.isInteger(grace) && grace >= needed,
  `terminationGracePeriodSeconds ${grace} < preStop ${sleepSeconds} s + drain ${drainSeconds} s + margin ${MARGIN_SECONDS} s`);

// --- Services and PodDisruptionBudget -------------------------------------------------------------------

const services = ofKind("Service").filter((s) => s.spec?.selector && labelsMatch(s.spec.selector, podLabels));
const servesGrpc = (s) => (s.spec.ports || []).some((p) => p.port === GRPC_PORT &&
  (p.targetPort === "grpc" || p.targetPort === GRPC_PORT));
const headless = services.filter((s) => s.spec.clusterIP === "None" && servesGrpc(s));
const regular = services.filter((s) => s.spec.clusterIP !== "None" && (s.spec.type ?? "ClusterIP") === "ClusterIP" && servesGrpc(s));
check(headless.length === 1, `expected one headless Service (clusterIP: None) for port ${GRPC_PORT} selecting the pods, found ${headless.length}`);
check(regular.length === 1, `expected one ClusterIP Service for port ${GRPC_PORT} selecting the pods, found ${regular.length}`);
for (const s of ofKind("Service")) {
  check(s.spec?.selector && Object.keys(s.spec.selector).length > 0 && labelsMatch(s.spec.selector, podLabels),
    `${nameOf(s)} does not select the Deployment's pods`);
}

const budgets = ofKind("PodDisruptionBudget");
check(budgets.length === 1, `expected one PodDisruptionBudget, found ${budgets.length}`);
for (const pdb of budgets) {
  check(pdb.apiVersion === "policy/v1", `${nameOf(pdb)} is ${pdb.apiVersion}, not policy/v1`);
  const selector = pdb.spec?.selector || {};
  check(selector.matchLabels && Object.keys(selector.matchLabels).length > 0 && !selector.matchExpressions &&
      labelsMatch(selector.matchLabels, podLabels),
    `${nameOf(pdb)} selector does not select the Deployment's pod labels`);
  check(pdb.spec?.maxUnavailable !== undefined || pdb.spec?.minAvailable !== undefined,
    `${nameOf(pdb)} sets neither maxUnavailable nor minAvailable`);
  if (Number.isInteger(pdb.spec?.minAvailable)) {
    check(pdb.spec.minAvailable < spec.replicas, `${nameOf(pdb)} minAvailable would block every eviction`);
  }
}

// --- TLS and tokens ---------------------------------------------------------------------------------------

// The Secret key behind FILE: a read-only mount of a Secret volume over FILE's directory.
function secretKeyFor(file, what) {
  if (!check(typeof file === "string" && file.startsWith("/"), `config ${what} is not an absolute path: ${file}`)) return;
  const mount = (container.volumeMounts || []).find((m) => path.posix.dirname(file) === m.mountPath);
  if (!check(mount, `config ${what} ${file} is not in a mounted volume`)) return;
  check(mount.readOnly === true, `volume ${mount.name} (holding ${what}) is not mounted readOnly`);
  const volume = (pod.volumes || []).find((v) => v.name === mount.name);
  if (!check(volume?.secret?.secretName, `volume ${mount.name} (holding ${what}) is not a Secret`)) return;
  const secret = ofKind("Secret").find((s) => s.metadata.name === volume.secret.secretName);
  if (!check(secret, `Secret ${volume.secret.secretName} is not in this output`)) return;
  const key = path.posix.basename(file);
  check((secret.data && key in secret.data) || (secret.stringData && key in secret.stringData),
    `Secret ${secret.metadata.name} has no key ${key} (for ${what})`);
}

if (config) {
  if (tls) {
    check(tlsOn && config.tls.key_file, "config does not turn on tls (tls.cert_file and tls.key_file)");
    check(config.auth?.tokens_file, "config does not set auth.tokens_file");
    secretKeyFor(config.tls?.cert_file, "tls.cert_file");
    secretKeyFor(config.tls?.key_file, "tls.key_file");
    secretKeyFor(config.auth?.tokens_file, "auth.tokens_file");
  } else {
    check(config.tls === undefined, "config turns on tls (expected plaintext)");
    check(config.auth === undefined, "config turns on auth (expected no tokens)");
    check(ofKind("Secret").length === 0, "output holds a Secret (expected none)");
  }
}

finish(`${file}: ${deployment.metadata.name} x${spec.replicas}, grace ${grace} s >= ${sleepSeconds} + ${drainSeconds} + ${MARGIN_SECONDS}, ` +
  `${tlsOn ? "tls + tokens from Secret" : "plaintext"}, grpc probes on ${healthPort}, ` +
  `services ${[...regular, ...headless].map((s) => s.metadata.name).join(" + ")}, pdb ${budgets.map((b) => b.metadata.name).join()}`);
