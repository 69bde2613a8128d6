#!/usr/bin/env node
// Validate one .gltf or .glb file with the Khronos glTF Validator and print its JSON report.
// Usage: node validate.js FILE [--max-issues N]
// Exit status: 0 when the report has no errors, 1 when it has, 2 when the file cannot be read.
"use strict";

const fs = require("fs");
const path = require("path");
const validator = require("gltf-validator");

function main(argv) {
  const args = argv.slice(2);
  if (args.length < 1) {
    console.error("usage: node validate.js FILE [--max-issues N]");
    return Promise.resolve(2);
  }
  const file = path.resolve(args[0]);
  const maxIndex = args.indexOf("--max-issues");
  const maxIssues = maxIndex >= 0 ? Number(args[maxIndex + 1]) : 0;
  let data;
  try {
    data = fs.readFileSync(file);
  } catch (err) {
    console.error(`${file}: cannot read: ${err.message}`);
    return Promise.resolve(2);
  }
  const folder = path.dirname(file);
  return validator
    .validateBytes(new Uint8Array(data), {
      uri: path.basename(file),
      maxIssues,
      writeTimestamp: false,
      externalResourceFunction: (uri) =>
        new Promise((resolve, reject) => {
          fs.readFile(path.resolve(folder, decodeURIComponent(uri)), (err, bytes) => {
            if (err) reject(err.toString());
            else resolve(new Uint8Array(bytes));
          });
        }),
    })
    .then(
      (report) => {
        process.stdout.write(JSON.stringify(report, null, 1) + "\n");
        return report.issues.numErrors > 0 ? 1 : 0;
      },
      (error) => {
        console.error(`${file}: validator could not parse the file: ${error}`);
        return 2;
      },
    );
}

main(process.argv).then((code) => {
  process.exitCode = code;
});
