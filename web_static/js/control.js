// Teach (new model, scan here, scan a route, build) and patrol (start against a model, scan
// here, run the route, finish). Each is a REST call that queues a job; the job's progress
// comes back over the event stream. Buttons that need the operator role are disabled for a
// viewer, and a 403 from the daemon is explained either way.
import { explain, roleAllows } from './api.js';

const $ = (id) => document.getElementById(id);

export class ControlView {
  constructor(app) {
    this.app = app;
    this.api = app.api;
    this.patrolId = null;
    this.jobs = [];
    const on = (id, fn) => $(id).addEventListener('click', () => this.run(id, fn));
    on('teach-create', async () => {
      const name = $('teach-name').value.trim() || 'reference';
      const m = await this.api.post('/api/v1/models', { name });
      await this.refreshModels(m.id);
      return `model #${m.id} '${m.name ?? name}' created`;
    });
    on('teach-scan', async () => this.job(await this.api.post(`/api/v1/models/${this.model('teach')}/scans`, {}), 'reference scan'));
    on('teach-route', async () => this.job(await this.api.post(`/api/v1/models/${this.model('teach')}/run`,
      { route: this.route('teach') }), 'reference route + build'));
    on('teach-build', async () => this.job(await this.api.post(`/api/v1/models/${this.model('teach')}/build`, {}), 'model build'));
    on('patrol-start', async () => {
      const world = $('patrol-world').value;
      if (world) await this.api.json('PUT', '/api/v1/sim/world', { variant: world });
      const p = await this.api.post('/api/v1/patrols', { model_id: this.model('patrol') });
      this.patrolId = p.id;
      return `patrol #${p.id} started against model #${this.model('patrol')}${world ? ` (world: ${world})` : ''}`;
    });
    on('patrol-scan', async () => this.job(await this.api.post(`/api/v1/patrols/${this.patrol()}/scans`, {}), 'patrol scan'));
    on('patrol-run', async () => this.job(await this.api.post(`/api/v1/patrols/${this.patrol()}/run`,
      { route: this.route('patrol'), finish: true }), 'patrol route + finish'));
    on('patrol-finish', async () => this.job(await this.api.post(`/api/v1/patrols/${this.patrol()}/finish`, {}), 'patrol finish'));
  }

  model(which) {
    const v = Number($(`${which}-model`).value);
    if (!v) throw new Error('choose a model first (create one under Teach)');
    return v;
  }

  route(which) {
    const v = $(`${which}-route-name`).value;
    if (!v) throw new Error('this daemon has no simulated route to run');
    return v;
  }

  patrol() {
    if (!this.patrolId) throw new Error('start a patrol first');
    return this.patrolId;
  }

  job(accepted, what) {
    // Its job.queued event may have come first.
    const seen = this.jobs.find((j) => j.id === accepted.job_id);
    if (seen) seen.what = what;
    else this.jobs.unshift({ id: accepted.job_id, what, state: 'queued', progress: 0 });
    this.renderJobs();
    return `${what}: job #${accepted.job_id} queued`;
  }

  async run(id, fn) {
    const button = $(id);
    button.disabled = true;
    try {
      this.message(await fn(), 'ok');
    } catch (err) {
      this.message(explain(err, button.textContent), 'error');
      if (err.status === 401) this.app.session.expired();
    } finally {
      this.applyRole();
    }
  }

  message(text, kind) {
    const m = $('control-message');
    m.textContent = text;
    m.dataset.kind = kind;
  }

  applyRole() {
    const role = this.app.session.role;
    const allowed = role && roleAllows(role, 'operator');
    for (const b of document.querySelectorAll('#view-control button[data-role]')) b.disabled = !allowed;
    const note = $('control-role');
    note.textContent = !role ? 'Sign in to teach or patrol.'
      : allowed ? '' : `Signed in as ${role}: teaching and patrolling need the operator role.`;
    note.dataset.kind = allowed ? '' : 'error';
  }

  async refreshModels(select) {
    const models = await this.app.scene.listModels();
    for (const which of ['teach', 'patrol']) {
      const s = $(`${which}-model`);
      const keep = select ?? Number(s.value);
      s.replaceChildren(...models.map((m) => {
        const o = document.createElement('option');
        o.value = m.id;
        o.textContent = `#${m.id} ${m.name} (${m.status ?? m.state ?? '?'})`;
        return o;
      }));
      if (keep && models.some((m) => m.id === keep)) s.value = String(keep);
    }
    if (!this.app.scene.available) this.message('This daemon has no teach/patrol routes (pipeline not integrated).', 'error');
  }

  async refreshWorld() {
    const s = $('patrol-world');
    let world = null;
    try { world = await this.api.get('/api/v1/sim/world'); } catch { /* not simulated */ }
    const variants = world?.variants || [];
    const current = world?.variant ?? '';
    // Routes of the scene ({name: stops}); the teach one preselects "reference", the
    // patrol one "patrol", when the scene has them.
    const routes = Object.entries(world?.routes || {});
    for (const [which, prefer] of [['teach', 'reference'], ['patrol', 'patrol']]) {
      const r = $(`${which}-route-name`);
      const keep = r.value;
      r.replaceChildren(...routes.map(([name, stops]) => {
        const o = document.createElement('option');
        o.value = name;
        o.textContent = `${name} (${stops} stops)`;
        return o;
      }));
      const want = routes.some(([n]) => n === keep) ? keep : routes.some(([n]) => n === prefer) ? prefer : '';
      if (want) r.value = want;
      r.disabled = !routes.length;
    }
    const names = [...new Set(['reference', ...variants.map((v) => v.name)])].filter((v) => v !== current);
    s.replaceChildren(...['', ...names].map((v) => {
      const o = document.createElement('option');
      o.value = v;
      o.textContent = v || (world ? `as it is (${current || 'reference'})` : 'n/a');
      return o;
    }));
    s.disabled = !world;
  }

  /** job.* events update the job log. */
  applyEvent(e) {
    if (e.type === 'sim.world') this.refreshWorld().catch(() => {});
    if (!e.type.startsWith('job.')) return;
    const d = e.data;
    let j = this.jobs.find((x) => x.id === d.job_id);
    if (!j) {
      j = { id: d.job_id, what: d.kind };
      this.jobs.unshift(j);
    }
    j.state = d.state;
    j.progress = d.progress;
    j.error = d.error;
    this.jobs = this.jobs.slice(0, 30);
    this.renderJobs();
    // model.scan / model.build / model.teach change a model's scans or status.
    if (e.type === 'job.finished' && /^model\./.test(d.kind || '')) this.refreshModels().catch(() => {});
  }

  renderJobs() {
    $('job-log').replaceChildren(...this.jobs.map((j) => {
      const li = document.createElement('li');
      li.dataset.jobId = j.id;
      li.dataset.state = j.state;
      li.textContent = `#${j.id} ${j.what}: ${j.state}${j.state === 'running' ? ` ${Math.round((j.progress || 0) * 100)} %` : ''}${j.error ? ` — ${j.error}` : ''}`;
      return li;
    }));
  }
}
