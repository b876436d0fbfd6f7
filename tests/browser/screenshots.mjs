// The dashboard screenshots of docs/images from a state directory that holds a finished
// paper_lab patrol (e.g. a copy of the one browser_tour leaves in /tmp/patrol-browser-tour-*):
// the first open alarm with its evidence, and the 3D view of it with its region's NDT
// ellipsoids. Not a test.
//   PATROLD=... PATROLCTL=... PATROL_WEB_DIR=... PATROL_NPM_DIR=... node screenshots.mjs STATE_DIR OUT_DIR [ALARM_ID]
// (default: the first alarm in the list, the newest).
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
