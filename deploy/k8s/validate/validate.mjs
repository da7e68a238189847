#!/usr/bin/env node
// Offline validation of Kubernetes manifests (e.g. the output of `kubectl kustomize`) against the
// Kubernetes API schemas, without a cluster:
//
//   node validate.mjs [FILE|-]        (no FILE or "-": read standard input)
//
// Every YAML document is checked twice:
//   1. kubernetes-models: the model class chosen by apiVersion + kind validates the object against
//      the API's OpenAPI schema (types, enums, required fields). An apiVersion/kind it does not
//      know is an error. It does NOT reject unknown fields.
//   2. TypeScript: all documents become `export const docN: <Kind> = {...};` in one generated .ts
//      file typed by kubernetes-types, compiled like `tsc --noEmit --strict`. Excess-property
//      checks reject unknown (e.g. misspelled) fields; wrong types and missing required fields
//      fail too. The generated file holds one property per line, so an error's line names the
//      field it is about.
//
// Output: "ok   KIND/NAME" per valid document on stdout; "FAIL document N KIND/NAME: FIELD: MESSAGE"
// per problem on stderr. Exit status 0 when every document is valid, 1 on any invalid document,
// 2 when the input or the installation is unusable.
//
// The packages are looked up in NODE_MODULES_DIR (a directory named node_modules, e.g. one
// installed by `npm ci --prefix DIR` from this directory's package.json and package-lock.json),
// else in node_modules next to this script. KEEP_TS=DIR keeps the generated .ts file in DIR.
//
// YAML is read as YAML 1.1 without timestamps, as Kubernetes reads it (sigs.k8s.io/yaml): an
// unquoted yes/no/on/off is a boolean, so `value: yes` in a string field is an error here too.
// Null-valued mapping entries are dropped, as the API server treats them as unset. Quantities
// (cpu, memory) must be strings ("500m", "1", "128Mi"): kubernetes-types types them as strings.

import fs from "node:fs";
import os from "node:os";
import path from "node:path";
import { createRequire } from "node:module";
import { fileURLToPath } from "node:url";

const here = path.dirname(fileURLToPath(import.meta.url));

function die(message) {
  console.error(`validate.mjs: ${message}`);
  process.exit(2);
}

// --- packages ----------------------------------------------------------------------------------

const nodeModules = path.resolve(process.env.NODE_MODULES_DIR || path.join(here, "node_modules"));
if (path.basename(nodeModules) !== "node_modules") {
  die(`NODE_MODULES_DIR must name a node_modules directory, not ${nodeModules}`);
}
for (const name of ["kubernetes-models", "kubernetes-types", "typescript", "yaml"]) {
  if (!fs.existsSync(path.join(nodeModules, name, "package.json"))) {
    die(`${name} is not installed in ${nodeModules} (run \`npm ci\` in ${here})`);
  }
}
// Resolves from nodeModules' parent, so nodeModules is the first node_modules searched.
const requireFromInstall = createRequire(path.join(path.dirname(nodeModules), "validate.cjs"));
const YAML = requireFromInstall("yaml");
const ts = requireFromInstall("typescript");

// --- input -------------------------------------------------------------------------------------

const args = process.argv.slice(2);
if (args.length > 1 || args[0] === "-h" || args[0] === "--help") {
  console.error("usage: node validate.mjs [FILE|-]");
  process.exit(2);
}
const inputName = args.length === 0 || args[0] === "-" ? "<stdin>" : args[0];
let text;
try {
  text = fs.readFileSync(inputName === "<stdin>" ? 0 : inputName, "utf8");
} catch (error) {
  die(`cannot read ${inputName}: ${error.message}`);
}

const yamlOptions = {
  version: "1.1",
  customTags: (tags) => tags.filter((tag) => tag.tag !== "tag:yaml.org,2002:timestamp"),
};

function dropNulls(value) {
  if (Array.isArray(value)) return value.map(dropNulls);
  if (value !== null && typeof value === "object") {
    const out = {};
    for (const [key, item] of Object.entries(value)) {
      if (item !== null) out[key] = dropNulls(item);
    }
    return out;
  }
  return value;
}

// docs[i] = { index (1-based among all YAML documents), label, obj, errors: [string] }
const docs = [];
YAML.parseAllDocuments(text, yamlOptions).forEach((parsed, i) => {
  const doc = { index: i + 1, label: "", obj: undefined, errors: [] };
  if (parsed.errors.length > 0) {
    doc.label = "(unparsable)";
    for (const error of parsed.errors) doc.errors.push(`YAML: ${error.message.split("\n")[0]}`);
    docs.push(doc);
    return;
  }
  const value = parsed.toJS({ maxAliasCount: 100 });
  if (value === null || value === undefined) return; // empty document, e.g. a trailing ---
  doc.obj = dropNulls(value);
  const obj = doc.obj;
  const isObject = typeof obj === "object" && !Array.isArray(obj);
  const kind = isObject && typeof obj.kind === "string" ? obj.kind : "?";
  const name = isObject && obj.metadata && typeof obj.metadata.name === "string"
    ? obj.metadata.name
    : "?";
  doc.label = `${kind}/${name}`;
  docs.push(doc);
});
if (docs.length === 0) die(`${inputName} holds no YAML documents`);

// --- apiVersion + kind -> kubernetes-models class and kubernetes-types interface -----------------

// kubernetes-types names a group's directory by its first label; the exceptions:
const typesGroupDirs = { "": "core", "internal.apiserver.k8s.io": "apiserverinternal" };

function resolveKind(obj) {
  if (typeof obj !== "object" || obj === null || Array.isArray(obj)) {
    return { error: "document is not a mapping" };
  }
  const { apiVersion, kind } = obj;
  if (typeof apiVersion !== "string" || apiVersion === "") return { error: "apiVersion: missing" };
  if (typeof kind !== "string" || kind === "") return { error: "kind: missing" };
  const match = /^(?:([a-z0-9][a-z0-9.-]*)\/)?(v[0-9]+(?:(?:alpha|beta)[0-9]+)?)$/.exec(apiVersion);
  if (!match) return { error: `apiVersion: "${apiVersion}" is not an apiVersion Kubernetes knows` };
  if (!/^[A-Z][A-Za-z0-9]*$/.test(kind)) return { error: `kind: "${kind}" is not a kind` };
  const group = match[1] || "";
  const version = match[2];
  const unknown = { error: `apiVersion/kind: ${apiVersion} ${kind} is not a known Kubernetes API type` };

  let model;
  try {
    const modulePath = group === "" ? `kubernetes-models/${version}/${kind}` : `kubernetes-models/${group}/${version}/${kind}`;
    model = requireFromInstall(modulePath)[kind];
  } catch (error) {
    if (error.code === "MODULE_NOT_FOUND" || error.code === "ERR_PACKAGE_PATH_NOT_EXPORTED") return unknown;
    throw error;
  }
  // Only top-level resources carry apiVersion and kind (v1/Container is a model but no resource).
  if (typeof model !== "function" || model.apiVersion !== apiVersion || model.kind !== kind) return unknown;

  const typesDir = typesGroupDirs[group] ?? group.split(".")[0];
  const typesFile = path.join(nodeModules, "kubernetes-types", typesDir, `${version}.d.ts`);
  if (!fs.existsSync(typesFile) || !fs.readFileSync(typesFile, "utf8").includes(`export interface ${kind} {`)) {
    return { error: `apiVersion/kind: ${apiVersion} ${kind} has no kubernetes-types declaration` };
  }
  return { model, typesModule: `kubernetes-types/${typesDir}/${version}`, kind };
}

// "/spec/template/spec/containers/0" -> "spec.template.spec.containers[0]"
function pointerToPath(pointer) {
  let out = "";
  for (const raw of pointer.split("/").slice(1)) {
    const part = raw.replace(/~1/g, "/").replace(/~0/g, "~");
    out = /^[0-9]+$/.test(part) ? `${out}[${part}]` : appendKey(out, part);
  }
  return out;
}

function appendKey(base, key) {
  const plain = /^[A-Za-z_$][A-Za-z0-9_$-]*$/.test(key);
  if (!plain) return `${base}[${JSON.stringify(key)}]`;
  return base === "" ? key : `${base}.${key}`;
}

// kustomize v5 writes a Secret's data as base64 wrapped over lines, and the API server's decoder
// (Go's encoding/base64) skips the line breaks; the schema's "byte" format does not.
function wrappedBase64(error, obj) {
  if (error.keyword !== "format" || error.params.format !== "byte") return false;
  let value = obj;
  for (const raw of (error.instancePath || "").split("/").slice(1)) {
    value = value?.[raw.replace(/~1/g, "/").replace(/~0/g, "~")];
  }
  if (typeof value !== "string") return false;
  const joined = value.replace(/[\r\n]/g, "");
  return /^(?:[A-Za-z0-9+/]{4})*(?:[A-Za-z0-9+/]{2}==|[A-Za-z0-9+/]{3}=)?$/.test(joined);
}

function modelErrors(model, obj) {
  try {
    new model(structuredClone(obj)).validate();
    return [];
  } catch (error) {
    if (!Array.isArray(error.errors)) return [`schema: ${error.message}`];
    return error.errors.filter((e) => !wrappedBase64(e, obj)).map((e) => {
      let field = pointerToPath(e.instancePath || "");
      let detail = "";
      if (e.keyword === "required") field = appendKey(field, e.params.missingProperty);
      if (e.keyword === "additionalProperties") field = appendKey(field, e.params.additionalProperty);
      if (e.keyword === "enum") detail = ` (${e.params.allowedValues.map((v) => JSON.stringify(v)).join(", ")})`;
      return `${field || "(document)"}: ${e.message}${detail} [schema]`;
    });
  }
}

// --- TypeScript source, one property per line ---------------------------------------------------

const lines = []; // generated source lines
const linePaths = []; // linePaths[i] = { doc, field } for lines[i], or null

function emitValue(prefix, value, field, indent, doc) {
  const push = (line) => {
    lines.push(line);
    linePaths.push({ doc, field });
  };
  if (Array.isArray(value)) {
    if (value.length === 0) return push(`${prefix}[]`);
    push(`${prefix}[`);
    value.forEach((item, i) => {
      emitValue(`${indent}  `, item, `${field}[${i}]`, `${indent}  `, doc);
      lines[lines.length - 1] += ",";
    });
    return push(`${indent}]`);
  }
  if (value !== null && typeof value === "object") {
    const entries = Object.entries(value);
    if (entries.length === 0) return push(`${prefix}{}`);
    push(`${prefix}{`);
    for (const [key, item] of entries) {
      const name = /^[A-Za-z_$][A-Za-z0-9_$]*$/.test(key) ? key : JSON.stringify(key);
      emitValue(`${indent}  ${name}: `, item, appendKey(field, key), `${indent}  `, doc);
      lines[lines.length - 1] += ",";
    }
    return push(`${indent}}`);
  }
  push(`${prefix}${JSON.stringify(value)}`);
}

const typed = [];
for (const doc of docs) {
  if (doc.obj === undefined) continue;
  const resolved = resolveKind(doc.obj);
  if (resolved.error) {
    doc.errors.push(resolved.error);
    continue;
  }
  const metadata = doc.obj.metadata;
  if (!metadata || (typeof metadata.name !== "string" && typeof metadata.generateName !== "string")) {
    doc.errors.push("metadata.name: missing (every object needs a name)");
  }
  doc.errors.push(...modelErrors(resolved.model, doc.obj));
  typed.push({ doc, ...resolved });
}

for (const [i, { typesModule, kind }] of typed.entries()) {
  lines.push(`import type { ${kind} as T${i} } from ${JSON.stringify(typesModule)};`);
  linePaths.push(null);
}
for (const [i, { doc }] of typed.entries()) {
  emitValue(`export const doc${doc.index}: T${i} = `, doc.obj, "", "", doc);
  lines[lines.length - 1] += ";";
}

// --- TypeScript check ----------------------------------------------------------------------------

if (typed.length > 0) {
  const work = fs.mkdtempSync(path.join(os.tmpdir(), "k8s-validate-"));
  try {
    // The generated file imports kubernetes-types through this link, as from a project of its own.
    fs.symlinkSync(nodeModules, path.join(work, "node_modules"), "dir");
    const source = path.join(work, "manifests.ts");
    fs.writeFileSync(source, `${lines.join("\n")}\n`);
    if (process.env.KEEP_TS) {
      fs.mkdirSync(process.env.KEEP_TS, { recursive: true });
      fs.copyFileSync(source, path.join(process.env.KEEP_TS, "manifests.ts"));
    }
    const program = ts.createProgram([source], {
      strict: true,
      noEmit: true,
      target: ts.ScriptTarget.ES2020,
      module: ts.ModuleKind.ESNext,
      moduleResolution: ts.ModuleResolutionKind.Node10,
      lib: ["lib.es5.d.ts"], // no DOM: the manifests need only the core types
      types: [],
      skipLibCheck: true,
    });
    for (const diagnostic of ts.getPreEmitDiagnostics(program)) {
      const message = ts.flattenDiagnosticMessageText(diagnostic.messageText, "\n")
        .split("\n")
        .map((line) => line.trim())
        .join(" / ");
      const where = diagnostic.file && diagnostic.start !== undefined
        ? diagnostic.file.getLineAndCharacterOfPosition(diagnostic.start).line
        : -1;
      const origin = diagnostic.file && path.resolve(diagnostic.file.fileName) === path.resolve(source)
        ? linePaths[where]
        : null;
      const text = `TS${diagnostic.code} ${message} [types]`;
      if (origin) {
        origin.doc.errors.push(`${origin.field || "(document)"}: ${text}`);
      } else {
        const file = diagnostic.file ? `${diagnostic.file.fileName}:${where + 1}: ` : "";
        console.error(`FAIL typescript: ${file}${text}`);
        process.exitCode = 1;
      }
    }
  } finally {
    fs.rmSync(work, { recursive: true, force: true });
  }
}

// --- report --------------------------------------------------------------------------------------

let invalid = 0;
for (const doc of docs) {
  if (doc.errors.length === 0) {
    console.log(`ok   ${doc.label}`);
    continue;
  }
  ++invalid;
  for (const error of doc.errors) console.error(`FAIL document ${doc.index} ${doc.label}: ${error}`);
}
const summary = `${docs.length - invalid} of ${docs.length} documents valid in ${inputName}`;
if (invalid > 0 || process.exitCode === 1) {
  console.error(`validate.mjs: ${summary}`);
  process.exit(1);
}
console.log(`validate.mjs: ${summary}`);
