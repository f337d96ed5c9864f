// The Khronos glTF-Validator (npm `gltf-validator`, the reference
// implementation of the glTF 2.0 spec's rules) on one .glb/.gltf file:
// prints {"errors", "warnings", "infos", "hints", "messages"} as JSON.
//
// usage: node tests/reference/gltf_validate.mjs FILE
// The validator is looked up in $TALKFACE_NODE_MODULES, else in
// target/reference-node/node_modules, where `./run test` installs it:
//   npm install --prefix target/reference-node gltf-validator@2.0.0-dev.3.10
import { createRequire } from 'module';
import { readFileSync } from 'fs';
import { dirname, join, resolve } from 'path';
import { fileURLToPath } from 'url';

const here = dirname(fileURLToPath(import.meta.url));
const modules = process.env.TALKFACE_NODE_MODULES || join(here, '..', '..', 'target', 'reference-node', 'node_modules');
const require = createRequire(join(resolve(modules), 'noop.js'));
const validator = require('gltf-validator');

const file = process.argv[2];
const bytes = new Uint8Array(readFileSync(file));
const report = await validator.validateBytes(bytes, {
  uri: file,
  maxIssues: 200,
  externalResourceFunction: (uri) => Promise.resolve(new Uint8Array(readFileSync(join(dirname(file), decodeURIComponent(uri))))),
});
const i = report.issues;
console.log(JSON.stringify({
  validator: report.validatorVersion,
  errors: i.numErrors, warnings: i.numWarnings, infos: i.numInfos, hints: i.numHints,
  messages: i.messages.map((m) => `${m.severity} ${m.code} ${m.pointer || ''} ${m.message}`),
}));
