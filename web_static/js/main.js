// The dashboard's entry: session, connection monitor (banner and retries), status bar,
// event stream, tabs, and the four views. window.patrolDashboard exposes the parts for the
// browser tests and for an operator's console.
import { Api, ApiError, explain } from './api.js';
import { EventStream } from './events.js';
import { StatusBar } from './status.js';
import { AlarmsView } from './alarms.js';
import { Session } from './session.js';
import { SceneData, regionBox } from './scene.js';
import { ControlView } from './control.js';
import { PlanView } from './plan.js';
import { paintLegend } from './colormap.js';

const $ = (id) => document.getElementById(id);
const HEALTH_MIN_MS = 1000;
const HEALTH_MAX_MS = 10000;

const api = new Api();
const status = new StatusBar();
const app = { api, status, showIn3D: null };
app.session = new Session(api, renderWho);
app.scene = new SceneData(api);
const alarms = new AlarmsView(app);
const control = new ControlView(app);
let view3d = null;        // created when the 3D tab is first shown (three.js loads then)
let view3dModule = null;
let sceneLoaded = false;
const sceneState = { modelId: null, patrolId: null, regions: [], poses: [], model: null };
const plan = new PlanView($('plan'), (r) => openRegion(r));

// --- connection: a banner while the daemon does not answer, retried with backoff --------
const monitor = { down: false, attempt: 0, timer: null, since: null };

api.onOutcome((ok, err) => {
  if (!ok && err?.unreachable) daemonDown();
});

function daemonDown() {
  if (monitor.down) return;
  monitor.down = true;
  monitor.attempt = 0;
  monitor.since = Date.now();
  status.setDaemon('bad', 'unreachable');
  scheduleHealth();
}

function scheduleHealth() {
  const delay = Math.min(HEALTH_MAX_MS, HEALTH_MIN_MS * 2 ** monitor.attempt);
  monitor.attempt += 1;
  showBanner(`The daemon at ${location.host} cannot be reached. Retrying in ${Math.round(delay / 1000)} s ` +
    `(attempt ${monitor.attempt}); alarms shown may be out of date.`);
  clearTimeout(monitor.timer);
  monitor.timer = setTimeout(checkHealth, delay);
}

async function checkHealth() {
  try {
    const res = await fetch('/health', { cache: 'no-store' });
    if (!res.ok) throw new Error(`health ${res.status}`);
  } catch {
    scheduleHealth();
    return;
  }
  monitor.down = false;
  clearTimeout(monitor.timer);
  hideBanner();
  await start();
}

function showBanner(text) {
  $('banner-text').textContent = text;
  $('banner').hidden = false;
}
function hideBanner() { $('banner').hidden = true; }
$('banner-retry').addEventListener('click', () => { clearTimeout(monitor.timer); checkHealth(); });

// --- the event stream ------------------------------------------------------------------
const stream = new EventStream(api, onEvent, (state, detail) => {
  if (state === 'live') status.setStream('ok', 'live');
  else if (state === 'connecting') status.setStream('warn', 'connecting');
  else status.setStream('bad', `offline, retry in ${Math.round(detail.retryInMs / 100) / 10} s`);
  if (state === 'offline' && detail.error instanceof ApiError && detail.error.status === 401) {
    app.session.expired();
  }
});

function onEvent(e) {
  status.applyEvent(e);
  alarms.applyEvent(e);
  control.applyEvent(e);
  if (e.type === 'alarm.raised' || e.type === 'detection.finished' ||
      (e.type === 'job.finished' && /^(model|patrol)\./.test(e.data?.kind || ''))) {
    sceneDirty();
  }
}

// --- session -------------------------------------------------------------------------
function renderWho(s) {
  const who = $('who');
  if (!s.role) who.textContent = s.error ? `signed out: ${s.error}` : 'not signed in';
  else who.textContent = `${s.anonymous ? 'anonymous' : s.name} (${s.role})`;
  $('sign-out').hidden = !api.token;
  control.applyRole();
  if (alarms.selected) alarms.renderAckState();
}

$('login').addEventListener('submit', async (e) => {
  e.preventDefault();
  const value = $('token').value.trim();
  if (!value) return;
  api.token = value;
  $('token').value = '';
  await start();
});
$('sign-out').addEventListener('click', async () => {
  api.token = '';
  stream.stop();
  await start();
});

/** Status snapshot and alarms list from REST (at start, after sign-in, after an outage). */
async function refresh() {
  const s = await api.get('/api/v1/status');
  status.applySnapshot(s);
  await alarms.load();
  return s;
}

async function start() {
  stream.stop();
  try {
    await app.session.probe();
  } catch (err) {
    if (err instanceof ApiError && err.unreachable) return;  // the monitor retries
    showBanner(explain(err, 'Starting'));
    return;
  }
  if (!app.session.role) {
    status.setDaemon('ok', 'up');
    status.setStream('unknown', 'signed out');
    alarms.open = [];
    alarms.renderList();
    showLoginHint();
    return;
  }
  hideLoginHint();
  try {
    const s = await refresh();
    stream.start(s.events?.last_seq ?? 0);
  } catch (err) {
    if (!(err instanceof ApiError && err.unreachable)) showBanner(explain(err, 'Loading'));
    return;
  }
  control.refreshModels().catch(() => {});
  control.refreshWorld().catch(() => {});
  if (sceneLoaded) loadScene();
}

function showLoginHint() {
  $('alarm-none').textContent = 'Sign in with an API token (patrolctl token create) to see alarms.';
  $('alarm-none').hidden = false;
  $('alarm-card').hidden = true;
  $('token').focus();
}
function hideLoginHint() { $('alarm-none').textContent = 'Select an alarm to see its evidence.'; }

// --- tabs ------------------------------------------------------------------------------
const tabs = [...document.querySelectorAll('[role="tab"]')];
function selectTab(tab) {
  for (const t of tabs) {
    const on = t === tab;
    t.setAttribute('aria-selected', String(on));
    t.tabIndex = on ? 0 : -1;
    $(t.getAttribute('aria-controls')).hidden = !on;
  }
  if (tab.id === 'tab-3d') ensure3D();
  if (tab.id === 'tab-plan' || tab.id === 'tab-3d') {
    if (!sceneLoaded) loadScene();
    plan.draw();
  }
}
for (const t of tabs) {
  t.addEventListener('click', () => selectTab(t));
  t.addEventListener('keydown', (e) => {
    const i = tabs.indexOf(t);
    const next = e.key === 'ArrowRight' ? tabs[(i + 1) % tabs.length]
      : e.key === 'ArrowLeft' ? tabs[(i - 1 + tabs.length) % tabs.length] : null;
    if (next) { next.focus(); selectTab(next); e.preventDefault(); }
  });
}

// --- 3D view and plan ------------------------------------------------------------------
paintLegend($('legend-bar'));
$('v3-colour').addEventListener('change', () => {
  const mode = $('v3-colour').value;
  $('legend-title').textContent = `${mode} score`;
  view3d?.setColouring(mode);
});
$('v3-show-model').addEventListener('change', (e) => view3d?.setVisible('model', e.target.checked));
$('v3-cut').addEventListener('change', (e) => view3d?.setCeilingCut(e.target.checked));
$('v3-show-diff').addEventListener('change', (e) => view3d?.setVisible('diff', e.target.checked));
$('v3-reset').addEventListener('click', () => view3d?.frame());
$('v3-show-ndt').addEventListener('change', () => showEllipsoids());

/** Margin around a region's box within which the model's Gaussians are shown, metres. */
const NDT_MARGIN_M = 0.3;
/** The most ellipsoids drawn for one region (the server spreads them over the box). */
const NDT_LIMIT = 400;

/**
 * The NDT ellipsoids of the selected region (the last one focused), when the toggle is on:
 * GET /models/{id}/ndt over the box's bounds grown by NDT_MARGIN_M.
 */
async function showEllipsoids() {
  const v = view3d;
  if (!v) return;
  const on = $('v3-show-ndt').checked;
  const r = sceneState.regions.find((x) => x.key === v.selectedKey);
  if (!on || !r || !sceneState.modelId) {
    v.setEllipsoids([]);
    if (on) $('v3-info').textContent = 'Select a region (its button on the right, or "show in 3D" of an alarm) to see its NDT ellipsoids.';
    return;
  }
  const lo = [0, 1, 2].map((i) => Math.min(...r.corners.map((c) => c[i])) - NDT_MARGIN_M);
  const hi = [0, 1, 2].map((i) => Math.max(...r.corners.map((c) => c[i])) + NDT_MARGIN_M);
  const bbox = [...lo, ...hi].map((x) => x.toFixed(3)).join(',');
  try {
    const res = await api.get(`/api/v1/models/${sceneState.modelId}/ndt?bbox=${bbox}&limit=${NDT_LIMIT}`);
    if (!$('v3-show-ndt').checked || v.selectedKey !== r.key) return;  // changed meanwhile
    v.setEllipsoids(res.items);
    $('v3-info').textContent = `${res.items.length} NDT Gaussians around ${r.label}` +
      (res.truncated ? ` (of ${res.matched}, evenly spread)` : '');
  } catch (err) {
    v.setEllipsoids([]);
    $('v3-info').textContent = explain(err, 'Loading the NDT ellipsoids');
  }
}
$('v3-model').addEventListener('change', () => {
  sceneState.modelId = Number($('v3-model').value) || null;
  sceneState.patrolId = null;
  loadScene();
});

async function ensure3D() {
  if (view3d) return view3d;
  if (!view3dModule) view3dModule = import('./view3d.js');
  const { View3D } = await view3dModule;
  if (view3d) return view3d;
  const v = new View3D($('v3-canvas'), (r) => openRegion(r));
  if (!v.init()) {
    $('v3-info').textContent = v.error;
    return null;
  }
  view3d = v;
  app.view3d = v;
  applyScene();
  v.frame();
  return v;
}

let sceneTimer = null;
function sceneDirty() {
  if (!sceneLoaded) return;
  clearTimeout(sceneTimer);
  sceneTimer = setTimeout(loadScene, 500);
}

/** Fetches the model, the latest patrol and its latest detection, and shows them. */
async function loadScene() {
  sceneLoaded = true;
  const info = (text) => { $('v3-info').textContent = text; $('plan-info').textContent = text; };
  const t0 = performance.now();
  try {
    const models = await app.scene.listModels();
    const select = $('v3-model');
    select.replaceChildren(...models.map((m) => {
      const o = document.createElement('option');
      o.value = m.id;
      o.textContent = `#${m.id} ${m.name}`;
      return o;
    }));
    const ready = models.filter((m) => (m.status ?? m.state) === 'ready');
    if (!sceneState.modelId || !models.some((m) => m.id === sceneState.modelId)) {
      sceneState.modelId = (ready[0] || models[0])?.id ?? null;
    }
    if (sceneState.modelId) select.value = String(sceneState.modelId);

    let model = null;
    if (sceneState.modelId) model = await app.scene.model(sceneState.modelId);
    // The change regions are the alarms (a patrol's regions fused across its poses), open
    // or acknowledged, so that every box opens an alarm.
    const all = (await api.get('/api/v1/alarms?limit=200')).items
      .filter((a) => a.state !== 'resolved' && (!sceneState.modelId || a.model_id === sceneState.modelId));
    const current = status.patrol && (!sceneState.modelId || status.patrol.model_id === undefined ||
      status.patrol.model_id === sceneState.modelId) ? status.patrol.id : null;
    const patrolId = current ?? all.find((a) => a.patrol_id)?.patrol_id ?? null;
    const patrol = app.scene.available ? await app.scene.patrol(patrolId).catch(() => null) : null;
    let detection = null;
    if (patrol?.detectionIds.length) {
      detection = await app.scene.detection(patrol.detectionIds[patrol.detectionIds.length - 1]);
    }
    const regions = all.map((a) => regionBox(a, all));
    sceneState.model = model;
    sceneState.detection = detection;
    sceneState.regions = regions;
    sceneState.poses = [...(model?.poses || []), ...(patrol?.poses || [])];
    applyScene();
    const pts = model?.cloud?.count ?? 0;
    const diff = detection?.cloud?.count ?? 0;
    info(models.length || !app.scene.available
      ? `${pts.toLocaleString()} model points, ${diff.toLocaleString()} difference points, ` +
        `${regions.length} regions, ${sceneState.poses.length} poses (${Math.round(performance.now() - t0)} ms)`
      : `No model yet; ${regions.length} alarm regions shown.`);
  } catch (err) {
    info(explain(err, 'Loading the 3D scene'));
  }
}

function applyScene() {
  const s = sceneState;
  plan.set({ model: s.model?.cloud || null, regions: s.regions, poses: s.poses });
  if (!view3d) return;
  view3d.setModelCloud(s.model?.cloud || null);
  view3d.setDifferenceCloud(s.detection?.cloud || null);
  view3d.setRegions(s.regions);
  view3d.setPoses(s.poses);
  $('v3-boxes').replaceChildren(...s.regions.map((r) => {
    const li = document.createElement('li');
    const b = document.createElement('button');
    b.type = 'button';
    b.textContent = r.label;
    b.dataset.key = r.key;
    b.addEventListener('click', () => { view3d.focus(r.key); showEllipsoids(); openRegion(r); });
    li.appendChild(b);
    return li;
  }));
}

/** A box was clicked: its alarm opens in the Alarms view. */
function openRegion(r) {
  if (r.alarmId === undefined) {
    $('v3-info').textContent = `Region ${r.label}: no alarm (seen from one pose only, or not fused yet).`;
    return;
  }
  selectTab($('tab-alarms'));
  alarms.select(r.alarmId);
}

app.showIn3D = async (alarm) => {
  selectTab($('tab-3d'));
  const v = await ensure3D();
  if (!v) return;
  // The alarm's model, and a scene that has its box (it may be newer than the scene).
  if (alarm.model_id && sceneState.modelId !== alarm.model_id) {
    sceneState.modelId = alarm.model_id;
    sceneState.patrolId = null;
    await loadScene();
  } else if (!sceneState.regions.some((r) => r.alarmId === alarm.id)) {
    await loadScene();
  }
  const key = sceneState.regions.find((r) => r.alarmId === alarm.id)?.key;
  if (key) { v.focus(key); showEllipsoids(); } else if (Array.isArray(alarm.centroid)) v.frame(alarm.centroid, 2);
};

window.patrolDashboard = { app, api, stream, status, alarms, control, plan, sceneState, get view3d() { return view3d; }, ensure3D, loadScene };

start().then(() => {
  window.patrolDashboard.ready = true;
  document.body.dataset.ready = 'true';
});
