// Drives gaze_monitor's web view in headless Chromium (Debian's
// /usr/bin/chromium) with playwright-core, for tests/web_view_test.cpp.
//
//   node web_view_driver.mjs MODULES_DIR URL OUT_DIR [SERVICE]
//
// Loads URL, waits for data, takes OUT_DIR/first.png, waits for newer cycles
// and takes OUT_DIR/second.png. With SERVICE (live): checks it is shown up,
// writes OUT_DIR/ready-to-kill, waits (up to 30 s) for OUT_DIR/killed (the
// test's kill -9, its time in ms since the epoch inside), then polls the same
// page until SERVICE (by name, whatever its instance) is shown down and takes OUT_DIR/down.png. Prints one
// JSON object on stdout; every wait is bounded; exit 0 unless the browser
// could not be driven at all (the test judges the JSON).
import fs from 'node:fs';
import path from 'node:path';

const [modules, url, out, service] = process.argv.slice(2);
const { chromium } = await import(path.join(modules, 'playwright-core', 'index.mjs'));
const result = { console_errors: [], page_errors: [], external_requests: [], failed_requests: [] };
const sleep = ms => new Promise(r => setTimeout(r, ms));

const browser = await chromium.launch({
  executablePath: process.env.GAZE_CHROMIUM || '/usr/bin/chromium',
  // root in CI: no sandbox; a small /dev/shm in containers: not used.
  args: ['--no-sandbox', '--disable-gpu', '--disable-dev-shm-usage', '--no-first-run', '--disable-background-networking'],
  timeout: 30000,
});
try {
  const page = await browser.newPage({ viewport: { width: 1400, height: 1100 } });
  const origin = new URL(url).origin;
  page.on('console', m => { if (m.type() === 'error') result.console_errors.push(m.text()); });
  page.on('pageerror', e => result.page_errors.push(String(e)));
  page.on('request', r => { if (!r.url().startsWith(origin)) result.external_requests.push(r.url()); });
  page.on('requestfailed', r => result.failed_requests.push(r.url() + ' ' + (r.failure() ? r.failure().errorText : '')));

  const snapshot = async () => page.evaluate(() => ({
    updates: Number(document.body.dataset.updates || 0),
    last_seq: Number(document.body.dataset.lastSeq || 0),
    cycles_total: document.getElementById('cycles-total').textContent,
    latest_time: document.getElementById('latest-time').textContent,
    mode: document.getElementById('mode').textContent,
    status: document.getElementById('ctl-status').textContent,
    joints: document.querySelectorAll('.joint').length,
    health: Object.fromEntries([...document.querySelectorAll('#health tr[data-service] td[data-health]')]
      .map(td => [td.parentElement.dataset.service, td.dataset.health])),
    canvases: document.querySelectorAll('canvas').length,
    // app.js's own arrays: the charts' x must be in time order.
    time_ordered: data.t.every((v, i, a) => i === 0 || a[i - 1] <= v),
    points: data.t.length,
  }));

  await page.goto(url, { waitUntil: 'load', timeout: 15000 });
  await page.waitForFunction(() => Number(document.body.dataset.lastSeq || 0) > 0, null, { timeout: 20000 });
  await sleep(300);
  result.first = await snapshot();
  await page.screenshot({ path: path.join(out, 'first.png'), fullPage: true });
  if (result.first.mode === 'live') {
    await page.waitForFunction(s => Number(document.body.dataset.lastSeq || 0) > s, result.first.last_seq,
                               { timeout: 10000 }).catch(() => {});
    await sleep(1500);
  } else {
    await sleep(1500);
  }
  result.second = await snapshot();
  await page.screenshot({ path: path.join(out, 'second.png'), fullPage: true });

  if (service) {
    result.service_up_before = result.second.health[service] === 'up';
    fs.writeFileSync(path.join(out, 'ready-to-kill'), String(Date.now()));
    const killedFile = path.join(out, 'killed');
    const waitEnd = Date.now() + 30000;
    while (!fs.existsSync(killedFile) && Date.now() < waitEnd) await sleep(20);
    if (fs.existsSync(killedFile)) {
      const killedAt = Number(fs.readFileSync(killedFile, 'utf8'));
      const ok = await page.waitForFunction(name => {
        const td = document.querySelector(`#health tr[data-service="${name}"] td[data-health]`);
        return td && td.dataset.health === 'down';
      }, service, { timeout: 15000, polling: 50 }).then(() => true).catch(() => false);
      result.down_after_ms = ok ? Date.now() - killedAt : null;
      result.after_kill = await snapshot();
      await page.screenshot({ path: path.join(out, 'down.png'), fullPage: true });
    } else {
      result.down_after_ms = null;
      result.kill_timeout = true;
    }
  }
} finally {
  await browser.close();
}
console.log(JSON.stringify(result));
