// Drives gaze_monitor's web view during a goal run (tests/goal_monitoring_test.cpp)
// in headless Chromium (Debian's /usr/bin/chromium) with playwright-core.
//
//   node web_view_goals_driver.mjs MODULES_DIR URL OUT_DIR
//
// Loads URL; waits (up to 45 s) until the header shows a LOOK_AT_POINT goal
// REACHED and snapshots the header (OUT_DIR/look_at.png); then waits (up to
// 45 s) for the RELAX goal and snapshots the header and the goal event list
// (OUT_DIR/relax.png). Prints one JSON object on stdout; exit 0 unless the
// browser could not be driven at all (the test judges the JSON).
import path from 'node:path';

const [modules, url, out] = process.argv.slice(2);
const { chromium } = await import(path.join(modules, 'playwright-core', 'index.mjs'));
const result = { console_errors: [], page_errors: [] };

const browser = await chromium.launch({
  executablePath: process.env.GAZE_CHROMIUM || '/usr/bin/chromium',
  args: ['--no-sandbox', '--disable-gpu', '--disable-dev-shm-usage', '--no-first-run', '--disable-background-networking'],
  timeout: 30000,
});
try {
  const page = await browser.newPage({ viewport: { width: 1400, height: 1400 } });
  page.on('console', m => { if (m.type() === 'error') result.console_errors.push(m.text()); });
  page.on('pageerror', e => result.page_errors.push(String(e)));
  const header = async () => page.evaluate(() => {
    const t = id => document.getElementById(id).textContent;
    return { goal_id: t('goal-id'), mode: t('goal-mode'), state: t('goal-state'), error: t('error-now'),
             target0_error: t('target0-error-now'), status: t('ctl-status') };
  });
  const waitFor = async (mode, state) => page.waitForFunction(([m, s]) =>
    document.getElementById('goal-mode').textContent === m &&
    (s === null || document.getElementById('goal-state').textContent === s), [mode, state],
    { timeout: 45000, polling: 100 }).then(() => true).catch(() => false);

  await page.goto(url, { waitUntil: 'load', timeout: 15000 });
  result.look_at_seen = await waitFor('LOOK_AT_POINT', 'REACHED');
  result.look_at = await header();
  await page.screenshot({ path: path.join(out, 'look_at.png'), fullPage: true });
  result.relax_seen = await waitFor('RELAX', 'RELAXED');
  result.relax = await header();
  result.events = await page.evaluate(() => [...document.querySelectorAll('#gaze-events tbody tr')]
    .map(tr => ({ type: tr.dataset.type, goal: tr.dataset.goal, text: tr.lastElementChild.textContent })));
  await page.screenshot({ path: path.join(out, 'relax.png'), fullPage: true });
} finally {
  await browser.close();
}
console.log(JSON.stringify(result));
