// The dashboard screenshots of docs/images from a state directory that holds a finished
// paper_lab patrol (e.g. a copy of the one browser_tour leaves in /tmp/patrol-browser-tour-*):
// the first open alarm with its evidence, and the 3D view of it with its region's NDT
// ellipsoids. Not a test.
//   PATROLD=... PATROLCTL=... PATROL_WEB_DIR=... PATROL_NPM_DIR=... node screenshots.mjs STATE_DIR OUT_DIR [ALARM_ID]
// (default: the first alarm in the list, the newest). With pngquant installed (Debian's
// package) the PNGs are quantised to a palette, a third of their size or less, as docs/images
// keeps them.
import { execFileSync } from 'node:child_process';
import fs from 'node:fs';
import path from 'node:path';
import { Daemon, launch, openPage, requireEnvironment } from './harness.mjs';

const chromium = requireEnvironment();
const [stateDir, outDir, alarmId] = process.argv.slice(2);
const d = new Daemon(stateDir, 'hardware: {mode: sim}');
await d.start();
const op = d.token('operator', `screenshots-${Date.now()}`);
const b = await launch(chromium);
try {
  const { page } = await openPage(b, `${d.url}/ui/index.html`, { token: op });
  await page.waitForSelector('#alarm-list li button');
  await page.click(alarmId ? `#alarm-${alarmId}` : '#alarm-list li:first-child button');
  await page.waitForSelector('#ev-current[data-state="loaded"] canvas', { timeout: 15000 });
  await page.waitForSelector('#ev-reference[data-state="loaded"] canvas', { timeout: 15000 });
  await page.evaluate(() => window.scrollTo(0, 0));  // clicking an alarm far down scrolled the page
  await page.screenshot({ path: path.join(outDir, 'dashboard-alarm.png') });
  await page.click('#alarm-in-3d');
  await page.waitForFunction(() => window.patrolDashboard.sceneState.model?.cloud?.count > 0 &&
    window.patrolDashboard.view3d?.selectedKey, null, { timeout: 60000 });
  await page.check('#v3-show-ndt');
  await page.waitForFunction(() => window.patrolDashboard.view3d.groups.ndt.children.length > 0, null, { timeout: 15000 });
  await page.waitForTimeout(500);
  await page.screenshot({ path: path.join(outDir, 'dashboard-3d.png') });
  console.log(await page.textContent('#v3-info'));
} finally {
  await b.close();
  await d.stop();
}
if (fs.existsSync('/usr/bin/pngquant')) {
  for (const name of ['dashboard-alarm.png', 'dashboard-3d.png']) {
    const file = path.join(outDir, name);
    try {
      execFileSync('/usr/bin/pngquant', ['--force', '--skip-if-larger', '--strip', '--quality', '60-90', '--output', file, file]);
    } catch (err) {
      // 98: not smaller, 99: not within the quality; the original is kept either way.
      if (![98, 99].includes(err.status)) throw err;
    }
    console.log(`${name}: ${fs.statSync(file).size} bytes`);
  }
}
