// Page load and 3D frame time on a state directory that holds a patrol (e.g. the one
// browser_tour leaves in /tmp/patrol-browser-tour-*): not a test, a measurement.
//   PATROLD=... PATROLCTL=... PATROL_WEB_DIR=... PATROL_NPM_DIR=... node measure_3d.mjs STATE_DIR
import { Daemon, launch, openPage, requireEnvironment } from './harness.mjs';

const chromium = requireEnvironment();
const d = new Daemon(process.argv[2], 'hardware: {mode: sim}');
await d.start();
const op = d.token('operator', `measure-${Date.now()}`);
const b = await launch(chromium);
const { page, loadMs } = await openPage(b, `${d.url}/ui/index.html`, { token: op });
console.log(`page load (signed in): ${loadMs} ms`);
const t0 = Date.now();
await page.click('#tab-3d');
await page.waitForFunction(() => window.patrolDashboard.sceneState.model?.cloud?.count > 0, null, { timeout: 120000 });
console.log(`3D scene loaded in ${Date.now() - t0} ms: ${await page.textContent('#v3-info')}`);
await page.waitForTimeout(500);
console.log(JSON.stringify(await page.evaluate(() => window.patrolDashboard.view3d.measure(60))));
await b.close();
await d.stop();
