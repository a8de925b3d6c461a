// Runs the Khronos glTF-Validator (npm gltf-validator) on one file and prints its JSON report.
// Usage: node tests/gltf_validator.js FILE.glb|FILE.gltf   (NODE_PATH must reach the package)
const fs = require("fs");
const validator = require("gltf-validator");
const path = process.argv[2];
validator.validateBytes(new Uint8Array(fs.readFileSync(path)), {maxIssues: 200})
  .then((report) => { console.log(JSON.stringify(report)); })
  .catch((error) => { console.error(String(error)); process.exit(2); });
