// The demo tour from the dashboard, in headless Chromium against the real patrold on the
// simulated paper_lab: teach the reference tour, switch the world to its changed variant,
// run the patrol, watch the alarms arrive live, open one (both evidence images load),
// acknowledge it, see the 3D view render the model and the differences, switch colouring.
// By default the routes are the first five stops of each (the south side of the lab: desks,
// chairs B and C, the paper stripe), sent over REST as poses while the page watches, to
// keep the suite's time; PATROL_FULL_TOUR=1 runs both named routes whole from the
// dashboard's own buttons. PATROL_SAVE_SCREENSHOTS=DIR also writes the alarm and 3D views
// there as PNGs.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import fs from 'node:fs';
import path from 'node:path';
import { Daemon, launch, openPage, requireEnvironment, saveArtifact, tempDir, unexpected } from './harness.mjs';

const chromium = requireEnvironment();
const SCENE_FILE = `${process.env.PATROL_SOURCE_DIR}/hardware/sim/scenes/paper_lab.json`;
const CONFIG = `hardware: {mode: sim, sim: {scene: "${SCENE_FILE}"}}
jobs: {workers: 1, queue: 8, shutdown_grace_ms: 2000}`;
const REFUSED = ['status of 401', 'status of 403', 'status of 404'];
const SCENE = JSON.parse(fs.readFileSync(SCENE_FILE, 'utf8'));
const FULL = process.env.PATROL_FULL_TOUR === '1';
const STOPS = 5;
const TOUR_TIMEOUT_MS = FULL ? 1500000 : 600000;

/** The first STOPS stops of a route of the scene ([x, y, yaw in degrees]) as API poses. */
function poses(route) {
  return SCENE.routes[route].slice(0, STOPS).map(([x, y, yaw]) => ({ x_m: x, y_m: y, yaw_deg: yaw }));
}

let daemon;
let browser;
let operator;

before(async () => {
  daemon = new Daemon(tempDir('tour'), CONFIG);
  await daemon.start();
  operator = daemon.token('operator', 'alice');
  const models = await daemon.api('GET', '/api/v1/models', operator);
  if (models.status === 404) {
    console.log('SKIP: this patrold has no teach/patrol routes (GET /api/v1/models is 404)');
    await daemon.stop();
    process.exit(77);
  }
  browser = await launch(chromium);
});

after(async () => {
  await browser?.close();
  await daemon?.stop();
});

async function waitForText(page, selector, pattern, timeout = 8000) {
  await page.waitForFunction(([s, p]) => new RegExp(p).test(document.querySelector(s)?.textContent || ''),
    [selector, pattern.source], { timeout });
}

/** Clicks a control button that queues a job and returns the job's id, as the dashboard
 *  announces it ("...: job #N queued"): the job list alone would still show the previous job
 *  until the POST's answer arrives. */
async function clickForJob(page, selector) {
  await page.click(selector);
  await waitForText(page, '#control-message', /job #\d+ queued/, 20000);
  return Number(/job #(\d+) queued/.exec(await page.textContent('#control-message'))[1]);
}

/** Waits for the job `id` to succeed, from the dashboard's job log. */
async function waitForJob(page, timeout, id) {
  assert.ok(id, 'a job was queued');
  await page.waitForFunction((j) => {
    const li = document.querySelector(`#job-log li[data-job-id="${j}"]`);
    return li && ['succeeded', 'failed', 'cancelled'].includes(li.dataset.state);
  }, id, { timeout });
  const state = await page.getAttribute(`#job-log li[data-job-id="${id}"]`, 'data-state');
  assert.equal(state, 'succeeded', await page.textContent(`#job-log li[data-job-id="${id}"]`));
}

test('teach, patrol, alarms live, evidence, acknowledge, 3D view', { timeout: 2 * TOUR_TIMEOUT_MS + 60000 }, async () => {
  const t0 = Date.now();
  const { page, context, errors, loadMs } = await openPage(browser, `${daemon.url}/ui/index.html`, { token: operator });
  console.log(`page load: ${loadMs} ms`);
  await waitForText(page, '#st-stream', /live/);

  // Teach: a new model, the scene's reference route, built in the same job.
  await page.click('#tab-control');
  await page.fill('#teach-name', 'paper_lab reference');
  await page.click('#teach-create');
  await waitForText(page, '#control-message', /model #\d+ .* created/);
  const modelId = Number(await page.inputValue('#teach-model'));
  let teachJob;
  if (FULL) {
    teachJob = await clickForJob(page, '#teach-route');
  } else {
    const job = await daemon.api('POST', `/api/v1/models/${modelId}/run`, operator, { poses: poses('reference') });
    assert.equal(job.status, 202, job.text);
    teachJob = job.json.job_id;
    // A job started elsewhere shows in the status bar and the job log all the same.
    await waitForText(page, '#st-job-label', /model\.teach/, 20000);
  }
  await waitForJob(page, TOUR_TIMEOUT_MS, teachJob);
  const teachS = (Date.now() - t0) / 1000;

  // Patrol in the changed world; alarms arrive over the websocket while we watch.
  await page.waitForFunction(() => [...document.querySelectorAll('#patrol-model option')].some((o) => /ready/.test(o.textContent)));
  const variants = await page.$$eval('#patrol-world option', (os) => os.map((o) => o.value).filter(Boolean));
  assert.ok(variants.includes('changed'), `the simulated world has a changed variant: ${variants}`);
  await page.selectOption('#patrol-world', 'changed');
  await page.click('#patrol-start');
  await waitForText(page, '#control-message', /patrol #\d+ started/);
  if (FULL) {
    await waitForJob(page, TOUR_TIMEOUT_MS, await clickForJob(page, '#patrol-run'));
  } else {
    const patrolId = await page.evaluate(() => window.patrolDashboard.control.patrolId);
    const job = await daemon.api('POST', `/api/v1/patrols/${patrolId}/run`, operator, { poses: poses('patrol'), finish: true });
    assert.equal(job.status, 202, job.text);
    await waitForJob(page, TOUR_TIMEOUT_MS, job.json.job_id);
  }
  const patrolS = (Date.now() - t0) / 1000 - teachS;
  await page.click('#tab-alarms');
  await page.waitForSelector('#alarm-list li.fresh', { timeout: 10000 });
  const raised = await page.locator('#alarm-list li').count();
  console.log(`teach ${teachS.toFixed(1)} s, patrol ${patrolS.toFixed(1)} s, ${raised} alarms live`);
  // The alarms against the scene's ground truth (the integration test's box test).
  const listed = await daemon.api('GET', '/api/v1/alarms?limit=500', operator);
  const taught = await daemon.api('GET', `/api/v1/jobs/${teachJob}`, operator);
  const score = daemon.scoreAlarms(SCENE_FILE, 'changed', taught.json.result.T_world_model, listed.json.items);
  const kinds = {};
  for (const a of score.alarms) {
    kinds[a.kind] = (kinds[a.kind] ?? 0) + 1;
    console.log(`alarm ${a.id}: ${a.kind} at (${a.world.map((v) => v.toFixed(2)).join(', ')}) world, ` +
      `${a.changes.length ? `change ${a.changes.join(' ')}` : 'at NO change'}`);
  }
  console.log(`alarms by kind: ${JSON.stringify(kinds)}; changes found: ${score.found.join(' ')} ` +
    `(${score.found.length} of ${score.changes.length}); alarms at no change: ${score.false_alarms}`);
  assert.equal(score.alarms.length, raised, 'the dashboard lists every alarm raised');
  // The whole patrol sees every change; its first five stops (against a model of five
  // reference stops) at least one of those near them (B, C, b; they see more, across the lab).
  if (FULL) assert.deepEqual(score.found, score.changes, 'every change of the scene raised an alarm');
  else assert.ok(score.found.length >= 1, 'the first five stops raised an alarm at a change');
  assert.ok(raised >= 1);

  // Open the first alarm: both crops load.
  await page.click('#alarm-list li:first-child button');
  await page.waitForSelector('#ev-current[data-state="loaded"] canvas', { timeout: 10000 });
  await page.waitForSelector('#ev-reference[data-state="loaded"] canvas', { timeout: 10000 });
  const alarmId = Number(await page.getAttribute('#alarm-list li:first-child', 'data-alarm-id'));
  const dir = process.env.PATROL_SAVE_SCREENSHOTS;
  const alarmShot = await page.screenshot();
  saveArtifact('alarm-view.png', alarmShot);
  if (dir) await page.screenshot({ path: path.join(dir, 'dashboard-alarm.png') });

  await page.fill('#ack-note', 'tour: seen on the evidence');
  await page.click('#ack-button');
  await waitForText(page, '#ack-message', new RegExp(`#${alarmId} acknowledged by alice`));

  // 3D: the model cloud, the differences, the regions; the centre is not blank.
  await page.click('#alarm-in-3d');
  await page.waitForFunction(() => window.patrolDashboard.view3d && window.patrolDashboard.sceneState.model?.cloud?.count > 0,
    null, { timeout: 30000 });
  await page.click('#v3-reset');
  await page.waitForTimeout(300);
  const canvas = page.locator('#v3-canvas canvas');
  const spatial = await canvas.screenshot();
  const coverage = await page.evaluate(() => window.patrolDashboard.view3d.centreCoverage());
  console.log(`3D centre coverage: ${(coverage * 100).toFixed(1)} % of pixels lit`);
  assert.ok(coverage > 0.05, `the centre of the 3D view is not blank (${coverage})`);
  const stats = await page.evaluate(() => ({
    points: window.patrolDashboard.sceneState.model.cloud.count,
    diff: window.patrolDashboard.sceneState.detection?.cloud?.count ?? 0,
    regions: window.patrolDashboard.sceneState.regions.length,
  }));
  const frame = await page.evaluate(() => window.patrolDashboard.view3d.measure(60));
  console.log(`3D: ${stats.points} model points, ${stats.diff} difference points, ${stats.regions} regions; ` +
    `render ${frame.mean_ms.toFixed(1)} ms mean, ${frame.p95_ms.toFixed(1)} ms p95, ` +
    `${frame.wall_ms.toFixed(0)} ms per displayed frame (software GL)`);
  assert.ok(stats.regions >= 1);
  saveArtifact('3d-spatial.png', spatial);
  if (dir) await page.screenshot({ path: path.join(dir, 'dashboard-3d.png') });

  await page.selectOption('#v3-colour', 'colour');
  await waitForText(page, '#legend-title', /colour score/);
  await page.waitForTimeout(300);
  const colour = await canvas.screenshot();
  saveArtifact('3d-colour.png', colour);
  if (stats.diff > 0) assert.notDeepEqual(colour, spatial, 'switching the colouring repaints the differences');

  // The plan view draws too.
  await page.click('#tab-plan');
  await page.waitForTimeout(200);
  const planCoverage = await page.evaluate(async () => {
    const { litShare } = await import('./js/view3d.js');
    const c = document.getElementById('plan');
    return litShare(c.getContext('2d'), c.width, c.height);
  });
  assert.ok(planCoverage > 0.01, `the plan draws the model (${planCoverage})`);

  assert.deepEqual(unexpected(errors, REFUSED), []);
  await context.close();
  console.log(`tour: ${((Date.now() - t0) / 1000).toFixed(1)} s`);
});
