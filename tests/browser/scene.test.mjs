// The 3D view and the plan against models and regions made in storage (browser_fixture):
// oriented region boxes as the API gives them, the reference tour's poses, a region's NDT
// ellipsoids, and (PATROL_BIG_MODEL=1) a 2-million-point model decimated by the server.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { Daemon, launch, openPage, requireEnvironment, tempDir, unexpected } from './harness.mjs';

const chromium = requireEnvironment();
const CONFIG = 'hardware: {mode: sim}\njobs: {workers: 1, queue: 4, shutdown_grace_ms: 2000}';
const REFUSED = ['status of 401', 'status of 403', 'status of 404'];
// The region's box: turned 30 degrees about z, then tilted 10 degrees about its x.
const YAW_DEG = 30;
const TILT_DEG = 10;
// JSON carries the boxes' floats to their last digit; three.js keeps doubles.
const FLOAT_TOLERANCE = 1e-6;

let daemon;
let browser;
let operator;
let model;
let ra;

before(async () => {
  daemon = new Daemon(tempDir('scene'), CONFIG);
  operator = daemon.token('operator', 'alice');
  model = daemon.makeModel('synthetic-room', 200000);
  ra = daemon.regionAlarm(model.model, 2.0, 1.0, YAW_DEG, TILT_DEG);
  await daemon.start();
  browser = await launch(chromium);
});

after(async () => {
  await browser?.close();
  await daemon?.stop();
});

const ui = () => `${daemon.url}/ui/index.html`;
const deg = Math.PI / 180;

function near(actual, expected, tol, what) {
  assert.equal(actual.length, expected.length, what);
  actual.forEach((a, i) => assert.ok(Math.abs(a - expected[i]) <= tol, `${what}[${i}]: ${a} vs ${expected[i]}`));
}

/** Rz(yaw) * Rx(tilt) as a quaternion [w, x, y, z]. */
function expectedQuaternion() {
  const [cz, sz] = [Math.cos(YAW_DEG * deg / 2), Math.sin(YAW_DEG * deg / 2)];
  const [cx, sx] = [Math.cos(TILT_DEG * deg / 2), Math.sin(TILT_DEG * deg / 2)];
  return [cz * cx, cz * sx, sz * sx, sz * cx];
}

/** Opens the page, shows the alarm in 3D (its model's scene) and waits for its box. */
async function alarmIn3D(page, alarmId) {
  await page.click(`#alarm-${alarmId}`);
  await page.click('#alarm-in-3d');
  await page.waitForFunction((k) => window.patrolDashboard.view3d?.drawnBox(k) !== null &&
    window.patrolDashboard.view3d?.selectedKey === k, `alarm-${alarmId}`, { timeout: 30000 });
}

test('the API gives a region\'s oriented box, the same in its alarm', async () => {
  const regions = await daemon.api('GET', `/api/v1/detections/${ra.detection}/regions`, operator);
  assert.equal(regions.status, 200);
  const box = regions.json.items.find((r) => r.id === ra.region).box;
  near(box.centre, [2.0, 1.0, 0.3], FLOAT_TOLERANCE, 'centre');
  near(box.half_extents, [0.45, 0.25, 0.3], FLOAT_TOLERANCE, 'half_extents');
  near(box.size, [0.9, 0.5, 0.6], FLOAT_TOLERANCE, 'size');
  near(box.quaternion_wxyz, expectedQuaternion(), FLOAT_TOLERANCE, 'quaternion_wxyz');
  // The matrix is the quaternion's rotation: its first column is the first axis.
  const R = box.rotation_row_major;
  near([R[0], R[3], R[6]], box.axes[0], 0, 'axes[0] = column 0');
  near(box.axes[0], [Math.cos(YAW_DEG * deg), Math.sin(YAW_DEG * deg), 0], FLOAT_TOLERANCE, 'first axis');
  const alarm = await daemon.api('GET', `/api/v1/alarms/${ra.alarm}`, operator);
  assert.equal(alarm.json.region_id, ra.region);
  assert.deepEqual(alarm.json.box, box);
});

test('the 3D view draws the box with the API\'s orientation, the plan its footprint', async () => {
  const { page, context, errors } = await openPage(browser, ui(), { token: operator });
  const api = (await daemon.api('GET', `/api/v1/alarms/${ra.alarm}`, operator)).json.box;
  await alarmIn3D(page, ra.alarm);
  const drawn = await page.evaluate((k) => window.patrolDashboard.view3d.drawnBox(k), `alarm-${ra.alarm}`);
  near(drawn.quaternionWxyz, api.quaternion_wxyz, FLOAT_TOLERANCE, 'drawn rotation');
  near(drawn.centre, api.centre, FLOAT_TOLERANCE, 'drawn centre');
  near(drawn.size, api.size, FLOAT_TOLERANCE, 'drawn size');
  // The plan: the outline of the box's eight corners seen from above.
  await page.click('#tab-plan');
  const footprint = await page.evaluate((k) => window.patrolDashboard.plan.data.regions.find((r) => r.key === k)?.footprint,
    `alarm-${ra.alarm}`);
  const R = api.rotation_row_major;
  const corners = [];
  for (const a of [-1, 1]) for (const b of [-1, 1]) for (const c of [-1, 1]) {
    const l = [a * api.half_extents[0], b * api.half_extents[1], c * api.half_extents[2]];
    corners.push([0, 1].map((i) => api.centre[i] + R[3 * i] * l[0] + R[3 * i + 1] * l[1] + R[3 * i + 2] * l[2]));
  }
  // Every hull vertex is a corner, and every corner lies inside (or on) the hull.
  assert.ok(footprint.length >= 4, JSON.stringify(footprint));
  for (const v of footprint) assert.ok(corners.some((c) => Math.hypot(c[0] - v[0], c[1] - v[1]) < 1e-9), `vertex ${v}`);
  for (const c of corners) {
    for (let i = 0; i < footprint.length; i++) {
      const [p, q] = [footprint[i], footprint[(i + 1) % footprint.length]];
      const cross = (q[0] - p[0]) * (c[1] - p[1]) - (q[1] - p[1]) * (c[0] - p[0]);
      assert.ok(cross >= -1e-9, `corner ${c} left of every edge (counter-clockwise hull)`);
    }
  }
  // The longest hull edge runs along the box's first axis (30 degrees), not the map's x.
  let best = null;
  for (let i = 0; i < footprint.length; i++) {
    const [p, q] = [footprint[i], footprint[(i + 1) % footprint.length]];
    const len = Math.hypot(q[0] - p[0], q[1] - p[1]);
    if (!best || len > best.len) best = { len, angle: Math.atan2(q[1] - p[1], q[0] - p[0]) };
  }
  const off = Math.abs(((best.angle - YAW_DEG * deg) % Math.PI + Math.PI) % Math.PI);
  assert.ok(Math.min(off, Math.PI - off) < 2 * deg, `longest edge at ${best.angle / deg} deg`);
  assert.deepEqual(unexpected(errors, REFUSED), []);
  await context.close();
});

test('the reference tour\'s poses come with the model and are drawn apart from the patrol\'s', async () => {
  const m = await daemon.api('GET', `/api/v1/models/${model.model}`, operator);
  assert.equal(m.status, 200);
  const poses = m.json.reference_poses;
  assert.equal(poses.length, 4);
  assert.deepEqual(poses.map((p) => p.seq), [0, 1, 2, 3]);
  // The fixture's stops: (-2.5, -2) facing +x, then (2.5, -2) facing +y.
  near([poses[0].T_model_robot.x, poses[0].T_model_robot.y, poses[0].T_model_robot.yaw], [-2.5, -2.0, 0], 1e-9, 'stop 0');
  near([poses[1].T_model_robot.x, poses[1].T_model_robot.y, poses[1].T_model_robot.yaw], [2.5, -2.0, 90 * deg], 1e-9, 'stop 1');
  const { page, context, errors } = await openPage(browser, ui(), { token: operator });
  await alarmIn3D(page, ra.alarm);
  const counts = await page.evaluate(() => window.patrolDashboard.view3d.poseCounts());
  assert.equal(counts.reference, 4);
  const planPoses = await page.evaluate(() => window.patrolDashboard.plan.data.poses.filter((p) => p.kind === 'reference'));
  near(planPoses.map((p) => p.x), [-2.5, 2.5, 2.5, -2.5], 1e-9, 'plan reference x');
  assert.deepEqual(unexpected(errors, REFUSED), []);
  await context.close();
});

test('the NDT Gaussians of a box: numbers from the API, ellipsoids in the 3D view', async () => {
  // The crate at (2, 1, 0.25), 0.6 x 0.4 x 0.5 m turned 30 degrees, on the floor.
  const bbox = '1.5,0.5,0.05,2.5,1.5,0.6';
  const all = await daemon.api('GET', `/api/v1/models/${model.model}/ndt?bbox=${bbox}&limit=5000`, operator);
  assert.equal(all.status, 200, all.text);
  assert.ok(all.json.matched > 0 && all.json.items.length === all.json.matched && !all.json.truncated);
  const [lo, hi] = [bbox.split(',').slice(0, 3).map(Number), bbox.split(',').slice(3).map(Number)];
  for (const g of all.json.items) {
    g.mean.forEach((v, i) => assert.ok(v >= lo[i] && v <= hi[i], `mean ${g.mean} inside the box`));
    // The covariance is the axes' rotation of sigma^2: trace(C) = sum sigma^2.
    const C = g.covariance_row_major;
    const trace = C[0] + C[4] + C[8];
    const sum = g.sigma_m.reduce((s, x) => s + x * x, 0);
    assert.ok(Math.abs(trace - sum) < 1e-6 * Math.max(1, trace), `trace ${trace} vs ${sum}`);
    assert.ok(g.sigma_m[0] >= g.sigma_m[1] && g.sigma_m[1] >= g.sigma_m[2]);
    assert.ok(g.point_count >= 5);  // Sec. IV: a Gaussian needs 5 points
  }
  // The crate is red (180, 60, 40): some Gaussians there have its colour.
  assert.ok(all.json.items.some((g) => g.colour_mean && Math.abs(g.colour_mean[0] - 180) < 1 && Math.abs(g.colour_mean[1] - 60) < 1));
  const few = await daemon.api('GET', `/api/v1/models/${model.model}/ndt?bbox=${bbox}&limit=3`, operator);
  assert.equal(few.json.items.length, Math.min(3, all.json.matched));
  assert.equal(few.json.truncated, all.json.matched > 3);
  for (const bad of ['bbox=1,2,3', 'bbox=2,0,0,1,1,1', 'bbox=0,0,0,1,1,nan', 'limit=10']) {
    const r = await daemon.api('GET', `/api/v1/models/${model.model}/ndt?${bad}`, operator);
    assert.equal(r.status, 400, bad);
    assert.equal(r.json.parameter, 'bbox', bad);
  }

  const { page, context, errors } = await openPage(browser, ui(), { token: operator });
  await alarmIn3D(page, ra.alarm);
  assert.equal(await page.evaluate(() => window.patrolDashboard.view3d.groups.ndt.children.length), 0);
  const url = [];
  page.on('request', (r) => { if (r.url().includes('/ndt?')) url.push(r.url()); });
  await page.check('#v3-show-ndt');
  await page.waitForFunction(() => window.patrolDashboard.view3d.groups.ndt.children.length > 0, null, { timeout: 10000 });
  // As many ellipsoids as the API gives for the same query.
  assert.equal(url.length, 1);
  const target = new URL(url[0]);
  const same = await daemon.api('GET', target.pathname + target.search, operator);
  const meshes = await page.evaluate(() => window.patrolDashboard.view3d.groups.ndt.children.map((m) => ({
    position: m.position.toArray(), scale: m.scale.toArray() })));
  assert.equal(meshes.length, same.json.items.length);
  near(meshes[0].position, same.json.items[0].mean, FLOAT_TOLERANCE, 'ellipsoid centre');
  near(meshes[0].scale, same.json.items[0].sigma_m.map((s) => Math.max(2 * s, 0.005)), FLOAT_TOLERANCE, 'ellipsoid radii (2 sigma)');
  console.log(`NDT ellipsoids: ${meshes.length} drawn for ${target.search}`);
  await page.uncheck('#v3-show-ndt');
  await page.waitForFunction(() => window.patrolDashboard.view3d.groups.ndt.children.length === 0);
  assert.deepEqual(unexpected(errors, REFUSED), []);
  await context.close();
});

// About 30 s on 2 shared cores (6 s to make the model, 4-6 s for the first cloud request): not in
// the suite's time, so behind PATROL_BIG_MODEL=1.
const BIG = process.env.PATROL_BIG_MODEL === '1';
test('a 2-million-point model: the server decimates, the 3D view loads it in bounded time',
  { skip: BIG ? false : 'PATROL_BIG_MODEL=1 runs it (about 35 s)' }, async () => {
  const big = daemon.makeModel('two-million', 2000000);
  console.log(`fixture: ${big.points} points, ${big.gaussians} Gaussians, built and stored in ${big.build_s} s`);
  assert.equal(big.points, 2000000);
  // What the dashboard asks for (scene.js: voxel 4 cm, at most 300 000 points).
  const query = `/api/v1/models/${big.model}/cloud?voxel_m=0.04&max_points=300000`;
  const times = [];
  let bytes = 0;
  for (let i = 0; i < 2; i++) {
    const t0 = Date.now();
    const res = await fetch(daemon.url + query, { headers: { Authorization: `Bearer ${operator}` } });
    bytes = (await res.arrayBuffer()).byteLength;
    assert.equal(res.status, 200);
    times.push(Date.now() - t0);
  }
  const capped = await fetch(`${daemon.url}/api/v1/models/${big.model}/cloud?max_points=1000`, { headers: { Authorization: `Bearer ${operator}` } });
  assert.match(Buffer.from(await capped.arrayBuffer()).subarray(0, 200).toString('latin1'), /element vertex 1000\n/);
  console.log(`cloud request: ${times[0]} ms first (loads the model, decimates), ${times[1]} ms again ` +
    `(from the daemon's cache); ${(bytes / 1e6).toFixed(1)} MB`);
  // Generous bounds for 2 shared cores under load, yet real: the whole model as PLY would
  // be 2e6 x 15 bytes = 30 MB, the decimated one is under 300 000 points; the second is
  // sent from the cache (a few MB over loopback), not decimated again (4-6 s).
  assert.ok(bytes < 300000 * 15 + 1000, `${bytes} bytes`);
  assert.ok(times[1] < 2000, `the cached cloud request took ${times[1]} ms`);

  const { page, context, errors } = await openPage(browser, ui(), { token: operator });
  const t0 = Date.now();
  await page.click('#tab-3d');
  await page.waitForFunction(() => window.patrolDashboard.view3d !== null);
  await page.selectOption('#v3-model', String(big.model));
  await page.waitForFunction((id) => window.patrolDashboard.sceneState.modelId === id &&
    window.patrolDashboard.sceneState.model?.info?.id === id && window.patrolDashboard.sceneState.model?.cloud?.count > 0,
  big.model, { timeout: 60000 });
  const loadMs = Date.now() - t0;
  const count = await page.evaluate(() => window.patrolDashboard.sceneState.model.cloud.count);
  await page.waitForTimeout(300);
  const frames = await page.evaluate(() => window.patrolDashboard.view3d.measure(20));
  console.log(`3D scene of the 2M-point model: ${count} points shown, loaded in ${loadMs} ms; ` +
    `frame ${frames.mean_ms.toFixed(0)} ms mean, ${frames.p95_ms.toFixed(0)} ms p95 (software GL)`);
  assert.ok(count <= 300000 && count > 50000, `${count} points`);
  assert.ok(loadMs < 30000, `scene load ${loadMs} ms`);
  assert.ok(frames.p95_ms < 1000, `p95 frame ${frames.p95_ms} ms`);
  assert.deepEqual(unexpected(errors, REFUSED), []);
  await context.close();
});
