#!/usr/bin/env bash
# The Kubernetes manifests, offline (no cluster): each of deploy/k8s/{base,overlays/dev,
# overlays/production} is rendered with `kubectl kustomize`, validated against the Kubernetes API
# schemas and types (deploy/k8s/validate/validate.mjs), and checked for the invariants the
# schemas cannot see (invariants.mjs). Then manifests broken on purpose must fail validation.
#   k8s_test.sh
# Environment: KUBECTL (default kubectl; e.g. Debian's 1.20 one for kustomize v2.0.3),
# NODE_MODULES_DIR (an installed node_modules to use), else the packages of
# deploy/k8s/validate/package-lock.json are installed by `npm ci` into
# ${NEUROPOSE_BUILD_DIR:-<repo>/build}/k8s-validate and reused while the lock is unchanged.
# KEEP=1 keeps the work directory.
set -euo pipefail
readonly repo="$(cd "$(dirname "$0")/../.." && pwd)"
readonly k8s="$repo/deploy/k8s"
readonly validate_dir="$k8s/validate"
readonly kubectl="${KUBECTL:-kubectl}"
work="$(mktemp -d)"
cleanup() {
  if [ -n "${KEEP:-}" ]; then echo "kept $work"; else rm -rf "$work"; fi
}
trap cleanup EXIT
fail() {
  echo "FAIL: $*" >&2
  exit 1
}

for tool in "$kubectl" node npm openssl; do
  command -v "$tool" >/dev/null || fail "$tool is not installed"
done

# --- the validator's packages ------------------------------------------------------------------------

if [ -n "${NODE_MODULES_DIR:-}" ]; then
  node_modules="$(cd "$NODE_MODULES_DIR" && pwd)"
else
  install_dir="${NEUROPOSE_BUILD_DIR:-$repo/build}/k8s-validate"
  node_modules="$install_dir/node_modules"
  stamp="$(cat "$validate_dir/package.json" "$validate_dir/package-lock.json" | sha256sum | cut -d' ' -f1)"
  if [ "$(cat "$install_dir/.installed" 2>/dev/null)" != "$stamp" ] || [ ! -d "$node_modules" ]; then
    echo "installing the validator's packages into $install_dir"
    mkdir -p "$install_dir"
    rm -f "$install_dir/.installed"
    cp "$validate_dir/package.json" "$validate_dir/package-lock.json" "$install_dir/"
    npm ci --prefix "$install_dir" --no-audit --no-fund --loglevel=error >"$work/npm.log" 2>&1 ||
      fail "npm ci in $install_dir failed: $(tail -20 "$work/npm.log")"
    echo "$stamp" >"$install_dir/.installed"
  fi
fi
export NODE_MODULES_DIR="$node_modules"
for package in kubernetes-models kubernetes-types typescript yaml; do
  [ -f "$node_modules/$package/package.json" ] || fail "$package is missing from $node_modules"
done
echo "validator packages: $node_modules; kubectl: $("$kubectl" version --client 2>/dev/null | head -1)"

# --- a copy of deploy/k8s, with throwaway production secrets ------------------------------------------

# The source tree is only read: the secrets go into the copy, never next to the real ones.
mkdir -p "$work/k8s/overlays"
cp -r "$k8s/base" "$work/k8s/base"
cp -r "$k8s/overlays/dev" "$k8s/overlays/production" "$work/k8s/overlays/"
secrets="$work/k8s/overlays/production/secrets"
rm -f "$secrets/tls.crt" "$secrets/tls.key" "$secrets/tokens.json"
openssl req -x509 -newkey rsa:2048 -sha256 -days 1 -nodes -keyout "$secrets/tls.key" \
  -out "$secrets/tls.crt" -subj "/CN=neuroposed-headless.test.svc" \
  -addext "subjectAltName=DNS:neuroposed-headless.test.svc,DNS:neuroposed.test.svc" \
  >"$work/openssl.log" 2>&1 || fail "openssl could not make a test certificate: $(cat "$work/openssl.log")"
printf '[{"token": "%s", "client": "k8s-test", "priorities": [1, 2, 3], "weight": 1}]\n' \
  "$(openssl rand -hex 16)" >"$secrets/tokens.json"

# --- render, validate, check invariants ----------------------------------------------------------------

validate() { node "$validate_dir/validate.mjs" "$@"; }
invariants() { node "$validate_dir/invariants.mjs" "$@"; }

# check_overlay NAME DIR [invariants flags...]
check_overlay() {
  local name="$1" dir="$2"
  shift 2
  "$kubectl" kustomize "$work/k8s/$dir" >"$work/$name.yaml" 2>"$work/$name.err" ||
    fail "kubectl kustomize $dir failed: $(cat "$work/$name.err")"
  # kustomize v5 warns about the v2.0.3 syntax the overlays keep (bases, patchesStrategicMerge).
  grep -i warning "$work/$name.err" | sed "s|^|  $dir: kustomize |" || true
  validate "$work/$name.yaml" >"$work/$name.validate" 2>&1 ||
    fail "the rendered $dir does not validate:"$'\n'"$(cat "$work/$name.validate")"
  sed "s|^|  $dir: |" "$work/$name.validate"
  invariants "$work/$name.yaml" "$@" >"$work/$name.invariants" 2>&1 ||
    fail "the rendered $dir breaks invariants:"$'\n'"$(cat "$work/$name.invariants")"
  sed "s|^|  $dir: |" "$work/$name.invariants"
}

check_overlay base base --no-tls --min-replicas 2
check_overlay dev overlays/dev --no-tls --min-replicas 2
check_overlay production overlays/production --tls --min-replicas 3

# --- broken manifests must fail -------------------------------------------------------------------------

# mutate NAME JS: the rendered base with JS applied (doc(KIND) finds a document), as NAME.yaml.
mutate() {
  NODE_PATH="$node_modules" node -e '
    const fs = require("fs");
    const YAML = require("yaml");
    const [input, output, code] = process.argv.slice(1);
    const docs = YAML.parseAllDocuments(fs.readFileSync(input, "utf8")).map((d) => d.toJS());
    const doc = (kind) => docs.find((d) => d && d.kind === kind);
    new Function("doc", code)(doc);
    fs.writeFileSync(output, docs.map((d) => YAML.stringify(d)).join("---\n"));
  ' "$work/base.yaml" "$work/$1.yaml" "$2" || fail "mutate $1: the mutation did not apply"
}

# must_fail CHECKER NAME PATTERN: CHECKER (validate or invariants) rejects NAME.yaml (exit 1, not
# a usage error) with a message matching PATTERN.
must_fail() {
  local checker="$1" name="$2" pattern="$3" status=0
  "$checker" "$work/$name.yaml" >"$work/$name.out" 2>&1 || status=$?
  [ "$status" -ne 0 ] || fail "$checker accepted the broken manifest '$name'"
  [ "$status" -eq 1 ] || fail "$checker could not check '$name' (exit $status): $(cat "$work/$name.out")"
  grep -Eq -- "$pattern" "$work/$name.out" ||
    fail "$checker rejected '$name' without naming /$pattern/:"$'\n'"$(cat "$work/$name.out")"
  echo "  rejected $name: $(grep -E -m1 -- "$pattern" "$work/$name.out")"
}

echo "broken manifests:"
mutate misspelled-field 'const c = doc("Deployment").spec.template.spec.containers[0]; c.imagee = c.image; delete c.image;'
must_fail validate misspelled-field 'containers\[0\]\.imagee: .*does not exist in type .Container.'
mutate misspelled-service-field 'const s = doc("Service").spec; s.clusterIp = "None";'
must_fail validate misspelled-service-field 'spec\.clusterIp:'
mutate wrong-type 'doc("Deployment").spec.replicas = "two";'
must_fail validate wrong-type 'spec\.replicas: must be integer'
mutate wrong-type-pdb 'doc("PodDisruptionBudget").spec.maxUnavailable = true;'
must_fail validate wrong-type-pdb 'spec\.maxUnavailable:'
mutate unknown-kind 'doc("Deployment").kind = "Deploymnet";'
must_fail validate unknown-kind 'apps/v1 Deploymnet is not a known Kubernetes API type'
mutate unknown-api-version 'doc("Deployment").apiVersion = "apps/v2";'
must_fail validate unknown-api-version 'apps/v2 Deployment is not a known Kubernetes API type'
mutate missing-required 'delete doc("Deployment").spec.template.spec.containers[0].name;'
must_fail validate missing-required 'containers\[0\]\.name: must have required property'
mutate missing-selector 'delete doc("Deployment").spec.selector;'
must_fail validate missing-selector 'spec\.selector: must have required property'
mutate short-grace 'doc("Deployment").spec.template.spec.terminationGracePeriodSeconds = 12;'
must_fail invariants short-grace 'terminationGracePeriodSeconds 12 <'
mutate pdb-misses-pods 'doc("PodDisruptionBudget").spec.selector.matchLabels["app.kubernetes.io/name"] = "other";'
must_fail invariants pdb-misses-pods 'PodDisruptionBudget/neuroposed selector does not select'
mutate http-probe 'const c = doc("Deployment").spec.template.spec.containers[0]; c.readinessProbe = {httpGet: {port: 9464, path: "/metrics"}};'
must_fail invariants http-probe 'readinessProbe is not a grpc probe on the health port'
mutate loopback-config 'const m = doc("ConfigMap"); m.data["neuroposed.json"] = m.data["neuroposed.json"].replace("0.0.0.0:50051", "127.0.0.1:50051");'
must_fail invariants loopback-config 'config listen is 127.0.0.1:50051'

# The secret files must stay out of git.
if git -C "$repo" rev-parse --is-inside-work-tree >/dev/null 2>&1; then
  for file in tls.crt tls.key tokens.json; do
    git -C "$repo" check-ignore -q "deploy/k8s/overlays/production/secrets/$file" ||
      fail "deploy/k8s/overlays/production/secrets/$file is not ignored by git"
  done
fi

echo "PASS: base, dev and production render with $kubectl, validate, and hold their invariants; broken manifests fail"
