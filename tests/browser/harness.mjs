// What the browser tests share: the real patrold on a free loopback port with a temporary
// state directory, tokens from patrolctl, alarms from the fixture, and Debian's Chromium
// driven headless by playwright-core (from the build's node_modules, pinned by
// web_static/package-lock.json).
import { spawn, execFileSync } from 'node:child_process';
import { createRequire } from 'node:module';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';

export const env = {
  patrold: process.env.PATROLD,
  patrolctl: process.env.PATROLCTL,
  fixture: process.env.BROWSER_FIXTURE,
  webDir: process.env.PATROL_WEB_DIR,
  npmDir: process.env.PATROL_NPM_DIR,
  sourceDir: process.env.PATROL_SOURCE_DIR,
  artifacts: process.env.PATROL_ARTIFACTS || path.join(os.tmpdir(), 'patrol-browser-artifacts'),
};

const CHROMIUM_CANDIDATES = ['/usr/bin/chromium', '/usr/bin/chromium-browser'];

/** Exits 77 (ctest: skipped) with a message when the test cannot run here. */
export function requireEnvironment() {
  const missing = Object.entries({ PATROLD: env.patrold, PATROLCTL: env.patrolctl, PATROL_WEB_DIR: env.webDir, PATROL_NPM_DIR: env.npmDir })
    .filter(([, v]) => !v).map(([k]) => k);
  if (missing.length) {
    console.log(`SKIP: ${missing.join(', ')} not set (run through ctest)`);
    process.exit(77);
  }
  const chromium = CHROMIUM_CANDIDATES.find((p) => fs.existsSync(p));
  if (!chromium) {
    console.log('SKIP: Debian\'s Chromium is not installed (scripts/install-deps.sh browser installs it)');
    process.exit(77);
  }
  if (!fs.existsSync(path.join(env.webDir, 'vendor/three/three.module.js'))) {
    console.log(`SKIP: the dashboard is not staged in ${env.webDir} (build the patrol_web target)`);
    process.exit(77);
  }
  return chromium;
}

export function playwright() {
  const require = createRequire(path.join(env.npmDir, 'package.json'));
  return require('playwright-core');
}

export function tempDir(prefix) {
  return fs.mkdtempSync(path.join(os.tmpdir(), `patrol-browser-${prefix}-`));
}

export class Daemon {
  /** `config` is YAML; the dashboard is served from the staged web directory. */
  constructor(stateDir, config = '') {
    this.stateDir = stateDir;
    this.configFile = path.join(stateDir, 'patrold.yaml');
    fs.writeFileSync(this.configFile, `${config}\napi: {web_root: "${env.webDir}"}\n`);
    this.proc = null;
    this.port = 0;
    this.starts = 0;
  }

  get url() { return `http://127.0.0.1:${this.port}`; }
  get database() { return path.join(this.stateDir, 'patrol.db'); }

  /** Starts on `port` (0: the OS picks; a restart reuses the previous one). */
  async start(port = this.port) {
    const log = path.join(this.stateDir, `patrold-${this.starts++}.log`);
    this.log = log;
    const out = fs.openSync(log, 'w');
    this.proc = spawn(env.patrold, ['--config', this.configFile, '--listen', `127.0.0.1:${port}`,
      '--state-dir', this.stateDir], { stdio: ['ignore', out, out] });
    fs.closeSync(out);
    const exited = new Promise((resolve) => this.proc.once('exit', (code) => resolve(code)));
    const started = Date.now();
    for (;;) {
      const text = fs.readFileSync(log, 'utf8');
      const m = /listening on http:\/\/127\.0\.0\.1:(\d+)/.exec(text);
      if (m) { this.port = Number(m[1]); return; }
      const code = await Promise.race([exited, new Promise((r) => setTimeout(() => r(undefined), 20))]);
      if (code !== undefined) throw new Error(`patrold exited (${code}) at start:\n${text}`);
      if (Date.now() - started > 60000) throw new Error(`patrold did not start within 60 s:\n${text}`);
    }
  }

  /** SIGTERM and wait for the exit (SIGKILL after 15 s). */
  async stop() {
    if (!this.proc || this.proc.exitCode !== null) return;
    const p = this.proc;
    const done = new Promise((resolve) => p.once('exit', resolve));
    p.kill('SIGTERM');
    const timer = setTimeout(() => p.kill('SIGKILL'), 15000);
    await done;
    clearTimeout(timer);
  }

  token(role, name) {
    return execFileSync(env.patrolctl, ['token', 'create', '--role', role, '--name', name,
      '--state-dir', this.stateDir], { encoding: 'utf8', stdio: ['ignore', 'pipe', 'ignore'] }).trim();
  }

  revoke(name) {
    execFileSync(env.patrolctl, ['token', 'revoke', '--name', name, '--state-dir', this.stateDir],
      { stdio: 'ignore' });
  }

  /** An alarm as detection raises it (storage + its event); its id. */
  raiseAlarm(x, kind = 'appeared') {
    return Number(execFileSync(env.fixture, ['raise-alarm', this.database, String(x), kind], { encoding: 'utf8' }).trim());
  }

  /** A built model of a synthetic room of `points` points (browser_fixture model). */
  makeModel(name, points) {
    return JSON.parse(execFileSync(env.fixture, ['model', this.database, name, String(points)], { encoding: 'utf8' }));
  }

  /** Alarms (GET /api/v1/alarms items) against the simulated scene's ground truth, the
   *  model frame taken to the world by `T_world_model` (browser_fixture score-alarms). */
  scoreAlarms(scene, variant, T_world_model, alarms) {
    return JSON.parse(execFileSync(env.fixture, ['score-alarms', scene, variant],
      { encoding: 'utf8', input: JSON.stringify({ T_world_model, alarms }) }));
  }

  /** A patrol's region with an oriented box turned by yaw about z and tilt about x, and its alarm. */
  regionAlarm(model, x, y, yawDeg, tiltDeg) {
    return JSON.parse(execFileSync(env.fixture, ['region-alarm', this.database, String(model), String(x), String(y),
      String(yawDeg), String(tiltDeg)], { encoding: 'utf8' }));
  }

  async api(method, target, token, body) {
    const res = await fetch(this.url + target, {
      method,
      headers: { ...(token ? { Authorization: `Bearer ${token}` } : {}), ...(body ? { 'Content-Type': 'application/json' } : {}) },
      body: body ? JSON.stringify(body) : undefined,
    });
    const text = await res.text();
    let json = null;
    try { json = JSON.parse(text); } catch { /* not JSON */ }
    return { status: res.status, json, text };
  }
}

/** Chromium as the machine allows it: headless, no sandbox (root), no background traffic. */
export async function launch(executablePath) {
  const { chromium } = playwright();
  return chromium.launch({
    executablePath,
    headless: true,
    args: ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
      '--disable-background-networking', '--disable-component-update', '--disable-sync',
      '--use-angle=swiftshader', '--enable-unsafe-swiftshader'],
  });
}

/**
 * A page at `url` with console errors and uncaught exceptions collected in `errors`
 * (the dashboard must have none). Requests the test makes fail on purpose are allowed
 * through `expected` (substrings of the error text).
 */
export async function openPage(browser, url, { width = 1280, height = 720, token } = {}) {
  const context = await browser.newContext({ viewport: { width, height } });
  const page = await context.newPage();
  const errors = [];
  page.on('console', (msg) => { if (msg.type() === 'error') errors.push(`console: ${msg.text()}`); });
  page.on('pageerror', (err) => errors.push(`pageerror: ${err.message}`));
  if (token) {
    await context.addInitScript((t) => sessionStorage.setItem('patrold.token', t), token);
  }
  const t0 = Date.now();
  await page.goto(url);
  await page.waitForFunction(() => document.body.dataset.ready === 'true', null, { timeout: 15000 });
  return { context, page, errors, loadMs: Date.now() - t0 };
}

/**
 * Console errors other than the ones a test provoked: the browser logs every failed
 * request (a 403 the test asked for, a refused connection while the daemon is down).
 */
export function unexpected(errors, allowed = []) {
  return errors.filter((e) => !allowed.some((a) => e.includes(a)));
}

export function saveArtifact(name, buffer) {
  fs.mkdirSync(env.artifacts, { recursive: true });
  const file = path.join(env.artifacts, name);
  fs.writeFileSync(file, buffer);
  return file;
}
