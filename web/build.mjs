// Bundles src/ into dist/: one minified ES module (app.js, uPlot included), one stylesheet
// (app.css), index.html. No CDN, no source maps shipped (they would double the page weight).
import { build } from 'esbuild';
import { copyFile, mkdir, rename, rm, stat } from 'node:fs/promises';
import { dirname, join } from 'node:path';
import { fileURLToPath } from 'node:url';

const here = dirname(fileURLToPath(import.meta.url));
const dist = join(here, 'dist');
// Built beside dist/ and swapped in at the end, so a server serving dist/ never sees half a build.
const staging = join(here, 'dist.new');
const old = join(here, 'dist.old');

await rm(staging, { recursive: true, force: true });
await mkdir(join(staging, 'assets'), { recursive: true });
await build({
  entryPoints: { app: join(here, 'src/main.ts') },
  outdir: join(staging, 'assets'),
  bundle: true,
  format: 'esm',
  splitting: false,
  minify: true,
  target: 'es2020',
  legalComments: 'eof',
  logLevel: 'warning',
});
await copyFile(join(here, 'src/index.html'), join(staging, 'index.html'));
await rm(old, { recursive: true, force: true });
await rename(dist, old).catch((err) => { if (err.code !== 'ENOENT') throw err; });
await rename(staging, dist);
await rm(old, { recursive: true, force: true });

let total = 0;
for (const file of ['index.html', 'assets/app.js', 'assets/app.css']) {
  const { size } = await stat(join(dist, file));
  total += size;
  console.log(`  dist/${file}  ${(size / 1024).toFixed(1)} KiB`);
}
console.log(`  total ${(total / 1024).toFixed(1)} KiB (uncompressed)`);
