// Size of the built bundle (frontend/dist, without the 3D client, which viser serves at
// /viser/): every file raw and gzipped (level 9), the total, and a failure above the budget.
import { readdirSync, readFileSync, statSync } from "node:fs";
import { join, relative } from "node:path";
import { gzipSync } from "node:zlib";

const BUDGET_KB = Number(process.env.HILS_BUNDLE_BUDGET_KB ?? 150);
const dist = new URL("../dist/", import.meta.url).pathname;

function files(dir) {
  return readdirSync(dir).flatMap((name) => {
    const p = join(dir, name);
    return statSync(p).isDirectory() ? files(p) : [p];
  });
}

const rows = files(dist).map((p) => {
  const data = readFileSync(p);
  return { file: relative(dist, p), raw: data.length, gzip: gzipSync(data, { level: 9 }).length };
});
const kB = (n) => (n / 1000).toFixed(2).padStart(8);
console.log("bundle (frontend/dist, without the 3D client)");
console.log(`${"file".padEnd(40)}${"raw kB".padStart(9)}${"gzip kB".padStart(9)}`);
for (const r of rows.sort((a, b) => b.gzip - a.gzip)) console.log(`${r.file.padEnd(40)}${kB(r.raw)} ${kB(r.gzip)}`);
const total = rows.reduce((a, r) => ({ raw: a.raw + r.raw, gzip: a.gzip + r.gzip }), { raw: 0, gzip: 0 });
console.log(`${"total".padEnd(40)}${kB(total.raw)} ${kB(total.gzip)}   (budget ${BUDGET_KB} kB gzipped)`);
if (process.argv.includes("--json")) console.log(JSON.stringify({ files: rows, ...total, budget_kB: BUDGET_KB }));
if (total.gzip > BUDGET_KB * 1000) {
  console.error(`bundle is ${kB(total.gzip).trim()} kB gzipped: over the ${BUDGET_KB} kB budget`);
  process.exit(1);
}
