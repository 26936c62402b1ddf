// The viewer's draw time in real (not virtual) time: headless Chromium driven over its own
// DevTools pipe (--remote-debugging-pipe; no driver), the page loaded `runs` times, and each
// load's data-rendered-ms read from <body> (performance.now() when the view is drawn: ms since
// the navigation started, the page's fetches and the match included). A measurement, not a test
// (docs/viewer.md):
//   node tests/viewer_render_time.mjs 'http://127.0.0.1:PORT/?match=2,6' [runs]
import { spawn } from 'node:child_process';
import { mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';

const url = process.argv[2];
const runs = Number(process.argv[3] || 5);
if (!url) {
  console.error('usage: node tests/viewer_render_time.mjs URL [runs]');
  process.exit(2);
}
const profile = mkdtempSync(join(tmpdir(), 'srd-viewer-time-'));
const chrome = spawn('chromium', ['--headless', '--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
  '--no-first-run', '--hide-scrollbars', '--window-size=1280,720', `--user-data-dir=${profile}`,
  '--remote-debugging-pipe', 'about:blank'], { stdio: ['ignore', 'ignore', 'ignore', 'pipe', 'pipe'] });
const toChrome = chrome.stdio[3], fromChrome = chrome.stdio[4];
let next = 0, buffer = '';
const pending = new Map();
fromChrome.on('data', (chunk) => {
  buffer += chunk;
  for (let end; (end = buffer.indexOf('\0')) >= 0; buffer = buffer.slice(end + 1)) {
    const message = JSON.parse(buffer.slice(0, end));
    if (message.id && pending.has(message.id)) {
      pending.get(message.id)(message);
      pending.delete(message.id);
    }
  }
});
const send = (method, params = {}, sessionId = undefined) => new Promise((resolve) => {
  const message = { id: ++next, method, params, ...(sessionId ? { sessionId } : {}) };
  pending.set(message.id, resolve);
  toChrome.write(JSON.stringify(message) + '\0');
});
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

const { result: { targetId } } = await send('Target.createTarget', { url: 'about:blank' });
const { result: { sessionId } } = await send('Target.attachToTarget', { targetId, flatten: true });
const times = [];
let origin = 0;
for (let run = 0; run < runs; ++run) {
  await send('Page.navigate', { url }, sessionId);
  let state = '', ms = NaN, detail = '';
  for (let waited = 0; waited < 60000; waited += 50) {
    await sleep(50);
    const r = await send('Runtime.evaluate', {
      expression: 'document.body ? [document.body.dataset.state, document.body.dataset.renderedMs, performance.timeOrigin, ' +
        'JSON.stringify({ script: document.body.dataset.scriptMs, fetched: document.body.dataset.fetchedMs })] : []',
      returnByValue: true }, sessionId);
    const [s, t, o, parts] = r.result?.result?.value || [];
    if (o !== origin && (s === 'rendered' || s === 'error')) { state = s; ms = Number(t); origin = o; detail = parts; break; }
  }
  console.log(`run ${run + 1}: ${state || 'timeout'} ${ms} ms (marks: ${detail})`);
  if (state === 'rendered') times.push(ms);
}
chrome.kill();
await new Promise((resolve) => chrome.on('exit', resolve));
rmSync(profile, { recursive: true, force: true, maxRetries: 5 });
times.sort((a, b) => a - b);
console.log(`${url}: drawn in ${times.length ? times[Math.floor(times.length / 2)] : NaN} ms (median of ${times.length}), first ${times.length ? times[0] : NaN}..${times.at(-1)} ms`);
