// The dashboard in headless Chromium against the real patrold (alarms from the database,
// as detection raises them): sign-in, the live status bar, alarms arriving without a
// reload, evidence placeholders, acknowledgement and its refusals, the daemon going away
// and coming back (banner, retries, ?since= replay), tablet width and keyboard use.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { Daemon, launch, openPage, requireEnvironment, tempDir, unexpected } from './harness.mjs';

const chromium = requireEnvironment();
const CONFIG = 'hardware: {mode: sim}\njobs: {workers: 1, queue: 4, shutdown_grace_ms: 2000}';
// Failed requests the browser logs as console errors although the page handles them.
const REFUSED = ['status of 401', 'status of 403', 'status of 404'];

let daemon;
let browser;
const tokens = {};

before(async () => {
  daemon = new Daemon(tempDir('dashboard'), CONFIG);
  tokens.viewer = daemon.token('viewer', 'watcher');
  tokens.operator = daemon.token('operator', 'alice');
  tokens.admin = daemon.token('admin', 'root');
  await daemon.start();
  browser = await launch(chromium);
});

after(async () => {
  await browser?.close();
  await daemon?.stop();
});

const ui = () => `${daemon.url}/ui/index.html`;

async function waitForText(page, selector, pattern, timeout = 8000) {
  await page.waitForFunction(([s, p]) => new RegExp(p).test(document.querySelector(s)?.textContent || ''),
    [selector, pattern.source], { timeout });
}

test('a token signs in, is kept in session storage only, and survives a reload', async () => {
  const { page, context, errors, loadMs } = await openPage(browser, ui());
  console.log(`page load (to dashboard ready, signed out): ${loadMs} ms`);
  await waitForText(page, '#who', /not signed in/);
  await page.fill('#token', tokens.operator);
  await page.press('#token', 'Enter');
  await waitForText(page, '#who', /alice \(operator\)/);
  await waitForText(page, '#st-stream', /live/);
  const stored = await page.evaluate(() => ({
    session: sessionStorage.getItem('patrold.token'), local: localStorage.length, cookie: document.cookie,
  }));
  assert.equal(stored.session, tokens.operator);
  assert.equal(stored.local, 0, 'nothing in localStorage');
  assert.equal(stored.cookie, '', 'no cookie');
  await page.reload();
  await page.waitForFunction(() => document.body.dataset.ready === 'true');
  await waitForText(page, '#who', /alice \(operator\)/);
  // Another tab (a new context here) does not share it.
  const other = await openPage(browser, ui());
  await waitForText(other.page, '#who', /not signed in/);
  await other.context.close();
  assert.deepEqual(unexpected(errors, REFUSED), []);
  await context.close();
});

test('a wrong token is refused with a clear message', async () => {
  const { page, context } = await openPage(browser, ui(), { token: 'ptk_not-a-real-token' });
  await waitForText(page, '#who', /signed out: .*unknown or revoked/);
  await context.close();
});

test('the status bar is live and a new alarm appears without a reload, highlighted', async () => {
  const { page, context, errors } = await openPage(browser, ui(), { token: tokens.operator });
  await waitForText(page, '#st-stream', /live/);
  await waitForText(page, '#st-daemon', /daemon: ready/);
  assert.equal(await page.getAttribute('#st-daemon', 'data-state'), 'ok');
  const before = await page.locator('#alarm-list li').count();
  const id = daemon.raiseAlarm(1.0);
  await page.waitForSelector(`#alarm-list li.fresh[data-alarm-id="${id}"]`, { timeout: 5000 });
  assert.equal(await page.locator('#alarm-list li').count(), before + 1);
  await waitForText(page, '#st-alarms', new RegExp(`${before + 1} open`));
  // Newest first.
  assert.equal(await page.locator('#alarm-list li').first().getAttribute('data-alarm-id'), String(id));
  assert.deepEqual(unexpected(errors, REFUSED), []);
  await context.close();
});

test('an alarm without evidence shows placeholders, and an operator acknowledges it with a note', async () => {
  const id = daemon.raiseAlarm(3.0, 'disappeared');
  const { page, context, errors } = await openPage(browser, ui(), { token: tokens.operator });
  await page.click(`#alarm-${id}`);
  await waitForText(page, '#alarm-title', new RegExp(`#${id}: disappeared`));
  await page.waitForSelector('#ev-current[data-state="missing"] .placeholder');
  await page.waitForSelector('#ev-reference[data-state="missing"] .placeholder');
  // The placeholders keep the layout: two boxes side by side, the same size.
  const boxes = await page.$$eval('.evidence-box', (els) => els.map((e) => e.getBoundingClientRect().toJSON()));
  assert.equal(boxes.length, 2);
  assert.ok(boxes[0].width > 150 && Math.abs(boxes[0].width - boxes[1].width) < 1, JSON.stringify(boxes));
  assert.ok(Math.abs(boxes[0].top - boxes[1].top) < 1, 'side by side at 1280x720');

  await page.fill('#ack-note', 'checked on camera: cleaner moved the bin');
  await page.click('#ack-button');
  await waitForText(page, '#ack-message', new RegExp(`Alarm #${id} acknowledged by alice`));
  assert.equal(await page.getAttribute('#ack-message', 'data-kind'), 'ok');
  await page.waitForSelector(`#alarm-list li[data-alarm-id="${id}"]`, { state: 'detached' });
  const stored = await daemon.api('GET', `/api/v1/alarms/${id}`, tokens.viewer);
  assert.equal(stored.json.state, 'acknowledged');
  assert.equal(stored.json.note, 'checked on camera: cleaner moved the bin');
  const audit = await daemon.api('GET', '/api/v1/audit?limit=50', tokens.admin);
  assert.ok(audit.json.items.some((e) => e.action === 'alarm.acknowledged' && e.target === `alarm/${id}` && e.actor === 'alice'));
  assert.deepEqual(unexpected(errors, REFUSED), []);
  await context.close();
});

test('a viewer trying to acknowledge gets a clear message and the alarm stays open', async () => {
  const id = daemon.raiseAlarm(5.0);
  const { page, context, errors } = await openPage(browser, ui(), { token: tokens.viewer });
  await waitForText(page, '#who', /watcher \(viewer\)/);
  await page.click(`#alarm-${id}`);
  await page.fill('#ack-note', 'I should not be able to');
  await page.click('#ack-button');
  await waitForText(page, '#ack-message', /not allowed: it needs the operator role.*watcher.*viewer/);
  assert.equal(await page.getAttribute('#ack-message', 'data-kind'), 'error');
  assert.equal((await daemon.api('GET', `/api/v1/alarms/${id}`, tokens.viewer)).json.state, 'open');
  // Teach and patrol controls are disabled for a viewer, and say why.
  await page.click('#tab-control');
  assert.equal(await page.isDisabled('#teach-create'), true);
  await waitForText(page, '#control-role', /need the operator role/);
  assert.deepEqual(unexpected(errors, REFUSED), []);
  await context.close();
});

test('a token revoked while the page is open: acknowledging says to sign in again', async () => {
  const token = daemon.token('operator', 'bob');
  const id = daemon.raiseAlarm(7.0);
  const { page, context, errors } = await openPage(browser, ui(), { token });
  await waitForText(page, '#who', /bob \(operator\)/);
  await page.click(`#alarm-${id}`);
  daemon.revoke('bob');
  await page.click('#ack-button');
  await waitForText(page, '#ack-message', /session has expired or the token is not valid.*Sign in again/);
  await waitForText(page, '#who', /signed out/);
  assert.equal(await page.evaluate(() => sessionStorage.getItem('patrold.token')), null);
  assert.deepEqual(unexpected(errors, REFUSED), []);
  await context.close();
});

test('the daemon going away: a banner and retries; back again, the stream resumes with ?since=', async () => {
  const { page, context, errors } = await openPage(browser, ui(), { token: tokens.operator });
  const sockets = [];
  page.on('websocket', (ws) => sockets.push(ws.url()));
  await waitForText(page, '#st-stream', /live/);
  const lastSeq = await page.evaluate(() => window.patrolDashboard.stream.lastSeq);
  assert.ok(lastSeq > 0);

  const t0 = Date.now();
  await daemon.stop();
  await page.waitForSelector('#banner:not([hidden])', { timeout: 5000 });
  console.log(`banner shown ${Date.now() - t0} ms after the daemon stopped`);
  await waitForText(page, '#banner-text', /cannot be reached\. Retrying in \d+ s/);
  await waitForText(page, '#st-daemon', /unreachable/);
  // While it is down an alarm is raised (the database is there; the daemon is not).
  const id = daemon.raiseAlarm(9.0, 'colour');
  await new Promise((r) => setTimeout(r, 1500));
  await daemon.start();
  await page.waitForSelector('#banner', { state: 'hidden', timeout: 15000 });
  await waitForText(page, '#st-stream', /live/, 15000);
  await page.waitForSelector(`#alarm-list li[data-alarm-id="${id}"]`, { timeout: 5000 });
  const resumed = sockets.filter((u) => u.includes(`since=${lastSeq}`));
  assert.ok(resumed.length >= 1, `a websocket reconnected with since=${lastSeq}: ${sockets.join(' ')}`);
  assert.ok(sockets.every((u) => !u.includes('ptk_')), 'no token in a websocket URL');
  assert.deepEqual(unexpected(errors, [...REFUSED, 'ERR_CONNECTION_REFUSED', 'WebSocket connection']), []);
  await context.close();
});

test('tablet width and keyboard only: open an alarm and acknowledge it', async () => {
  const id = daemon.raiseAlarm(11.0);
  const { page, context, errors } = await openPage(browser, ui(), { token: tokens.operator, width: 768, height: 1024 });
  const overflow = await page.evaluate(() => document.documentElement.scrollWidth - window.innerWidth);
  assert.ok(overflow <= 0, `no horizontal scrolling at 768 px (${overflow} px too wide)`);
  await page.focus(`#alarm-list li:first-child button`);
  await page.keyboard.press('Enter');
  await waitForText(page, '#alarm-title', new RegExp(`#${id}:`));
  await page.focus('#ack-note');
  await page.keyboard.type('keyboard only');
  await page.keyboard.press('Tab');
  assert.equal(await page.evaluate(() => document.activeElement.id), 'ack-button');
  await page.keyboard.press('Enter');
  await waitForText(page, '#ack-message', /acknowledged by alice/);
  const boxes = await page.$$eval('.evidence-box', (els) => els.map((e) => e.getBoundingClientRect().width));
  assert.ok(boxes.every((w) => w > 100), `evidence boxes keep their size: ${boxes}`);
  // The tabs move with the arrow keys.
  await page.focus('#tab-alarms');
  await page.keyboard.press('ArrowRight');
  assert.equal(await page.getAttribute('#tab-3d', 'aria-selected'), 'true');
  assert.deepEqual(unexpected(errors, REFUSED), []);
  await context.close();
});

test('the 3D view shows the open alarms as boxes; choosing one opens its alarm', async () => {
  const id = daemon.raiseAlarm(13.0);
  const { page, context, errors } = await openPage(browser, ui(), { token: tokens.operator });
  await page.click('#tab-3d');
  await page.waitForFunction(() => window.patrolDashboard.view3d !== null, null, { timeout: 10000 });
  await page.waitForSelector(`#v3-boxes button[data-key="alarm-${id}"]`);
  // A click on the box itself, where it is on the screen.
  await page.evaluate((k) => window.patrolDashboard.view3d.focus(k), `alarm-${id}`);
  await page.waitForTimeout(200);
  const at = await page.evaluate((k) => window.patrolDashboard.view3d.screenPosition(k), `alarm-${id}`);
  await page.mouse.click(at.x, at.y);
  await waitForText(page, '#alarm-title', new RegExp(`#${id}:`));
  assert.equal(await page.getAttribute('#tab-alarms', 'aria-selected'), 'true');
  assert.deepEqual(unexpected(errors, REFUSED), []);
  await context.close();
});
