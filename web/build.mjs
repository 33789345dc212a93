// Bundles src/ into dist/: one minified ES module (assets/app-HASH.js, uPlot included), one
// stylesheet (assets/app-HASH.css), index.html pointing at them. The content hash in the names
// matters: magcald serves /assets/* as immutable for a year, so a changed file must get a new
// name. No CDN, no source maps shipped (they would double the page weight).
import { build } from 'esbuild';
import { mkdir, readFile, rename, rm, stat, writeFile } from 'node:fs/promises';
import { dirname, join, relative } from 'node:path';
import { fileURLToPath } from 'node:url';

const here = dirname(fileURLToPath(import.meta.url));
const dist = join(here, 'dist');
// Built beside dist/ and swapped in at the end, so a server serving dist/ never sees half a build.
const staging = join(here, 'dist.new');
const old = join(here, 'dist.old');

await rm(staging, { recursive: true, force: true });
await mkdir(join(staging, 'assets'), { recursive: true });
const result = await build({
  entryPoints: { app: join(here, 'src/main.ts') },
  outdir: join(staging, 'assets'),
  bundle: true,
  format: 'esm',
  splitting: false,
  minify: true,
  target: 'es2020',
  legalComments: 'eof',
  entryNames: '[name]-[hash]',
  metafile: true,
  absWorkingDir: here,
  logLevel: 'warning',
});
const outputs = Object.keys(result.metafile.outputs).map((file) => relative(staging, join(here, file)));
const js = outputs.find((f) => /^assets\/app-[^/]+\.js$/.test(f));
const css = outputs.find((f) => /^assets\/app-[^/]+\.css$/.test(f));
if (!js || !css) throw new Error(`build produced no app js/css: ${outputs.join(', ')}`);
const html = (await readFile(join(here, 'src/index.html'), 'utf8'))
  .replace('assets/app.css', css).replace('assets/app.js', js);
if (!html.includes(js) || !html.includes(css)) throw new Error('src/index.html lost its assets/app.{js,css} references');
await writeFile(join(staging, 'index.html'), html);
await rm(old, { recursive: true, force: true });
await rename(dist, old).catch((err) => { if (err.code !== 'ENOENT') throw err; });
await rename(staging, dist);
await rm(old, { recursive: true, force: true });

let total = 0;
for (const file of ['index.html', js, css]) {
  const { size } = await stat(join(dist, file));
  total += size;
  console.log(`  dist/${file}  ${(size / 1024).toFixed(1)} KiB`);
}
console.log(`  total ${(total / 1024).toFixed(1)} KiB (uncompressed)`);
