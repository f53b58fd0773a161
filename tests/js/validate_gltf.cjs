// Validates glTF/GLB files with the Khronos glTF validator (npm `gltf-validator`, installed
// beside this script: `npm install --prefix tests/js --no-save gltf-validator@2.0.0-dev.3.10`)
// and exits 1 if any has an error: `node tests/js/validate_gltf.cjs FILE...`. Prints each
// report's counts and its messages of severity error or warning.
const fs = require("node:fs");
const validator = require("gltf-validator");

async function main() {
  let failed = 0;
  for (const path of process.argv.slice(2)) {
    const bytes = new Uint8Array(fs.readFileSync(path));
    const report = await validator.validateBytes(bytes, { maxIssues: 100 });
    const { numErrors, numWarnings, numInfos, numHints, messages } = report.issues;
    console.log(`${path}: ${numErrors} error(s), ${numWarnings} warning(s), ${numInfos} info(s), ${numHints} hint(s)`);
    for (const m of messages) {
      if (m.severity <= 1) {
        console.log(`  ${m.severity === 0 ? "error" : "warning"} ${m.code} at ${m.pointer}: ${m.message}`);
      }
    }
    if (numErrors > 0) failed++;
  }
  process.exit(failed ? 1 : 0);
}

main().catch((e) => {
  console.error(e);
  process.exit(2);
});
