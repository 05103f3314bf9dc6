#!/usr/bin/env node
// Runs the Khronos glTF Validator (npm package gltf-validator, installed by setup.sh) on GLB/glTF
// files. Prints each file's error, warning, info and hint counts and its errors; exits 1 when a
// file has errors (or warnings, with --strict), 2 when the validator is not installed.
// Usage: node tests/gltf_validate.js [--strict] FILE...
'use strict';
const fs = require('fs');
const path = require('path');
const os = require('os');

const cache = process.env.SAR_NPM_DIR ||
    path.join(process.env.XDG_CACHE_HOME || path.join(os.homedir(), '.cache'), 'sar', 'npm');
let validator;
try {
  validator = require(path.join(cache, 'node_modules', 'gltf-validator'));
} catch (e) {
  console.log(`SKIP: the glTF validator is not installed in ${cache} (./setup.sh installs it)`);
  process.exit(2);
}

const args = process.argv.slice(2);
const strict = args[0] === '--strict';
const files = strict ? args.slice(1) : args;
(async () => {
  let failed = false;
  for (const file of files) {
    const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(file)), {uri: path.basename(file)});
    const i = report.issues;
    const bad = i.numErrors > 0 || (strict && i.numWarnings > 0);
    failed = failed || bad;
    console.log(`${bad ? 'FAIL' : 'ok'}: ${file}: ${i.numErrors} errors, ${i.numWarnings} warnings, ${i.numInfos} infos, ` +
                `${i.numHints} hints (validator ${report.validatorVersion})`);
    for (const m of i.messages) {
      if (m.severity === 0 || (strict && m.severity === 1)) console.log(`  ${m.code} at ${m.pointer}: ${m.message}`);
    }
  }
  process.exit(failed ? 1 : 0);
})().catch((e) => {
  console.log(`FAIL: ${e}`);
  process.exit(1);
});
