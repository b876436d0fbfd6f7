// Alarms: the open ones newest first; the selected one with its evidence side by side
// (current and reference crops), its place in 3D, and acknowledgement with a note.
import { explain, roleAllows } from './api.js';
import { kindColour } from './colormap.js';

const $ = (id) => document.getElementById(id);

function fmtTime(unix) {
  if (typeof unix !== 'number') return '–';
  return new Date(unix * 1000).toLocaleString(undefined, { hour12: false });
}
function fmtNum(x, digits = 2) { return typeof x === 'number' ? x.toFixed(digits) : '–'; }

export class AlarmsView {
  /**
   * @param app  {api, session, showIn3D(alarm)}
   */
  constructor(app) {
    this.app = app;
    this.api = app.api;
    this.open = [];          // open alarms, newest first
    this.selected = null;
    this.evidenceUrls = [];
    $('ack-form').addEventListener('submit', (e) => { e.preventDefault(); this.acknowledge(); });
    $('alarm-in-3d').addEventListener('click', () => this.selected && app.showIn3D(this.selected));
    $('alarm-list').addEventListener('keydown', (e) => this.onListKey(e));
  }

  async load() {
    const page = await this.api.get('/api/v1/alarms?state=open&limit=200');
    this.open = page.items;
    this.renderList();
    if (this.selected) {
      const again = this.open.find((a) => a.id === this.selected.id);
      if (again) this.selected = again;
    }
  }

  byId(id) { return this.open.find((a) => a.id === id); }

  /** alarm.raised / alarm.acknowledged / alarm.resolved from the stream. */
  applyEvent(e) {
    const a = e.data;
    if (!a || typeof a.id !== 'number') return;
    if (e.type === 'alarm.raised') {
      if (this.byId(a.id)) return;
      this.open.unshift(a);
      this.open.sort((x, y) => y.id - x.id);
      this.renderList(a.id);
      this.announce(a);
    } else if (e.type === 'alarm.acknowledged' || e.type === 'alarm.resolved') {
      this.open = this.open.filter((x) => x.id !== a.id);
      this.renderList();
      if (this.selected && this.selected.id === a.id) {
        this.selected = { ...this.selected, ...a };
        this.renderFacts();
        this.renderAckState();
      }
    }
  }

  announce(a) {
    document.title = `(${this.open.length}) patrold`;
    if (!$('sound').checked) return;
    try {
      const ctx = this.audio || (this.audio = new AudioContext());
      const osc = ctx.createOscillator();
      const gain = ctx.createGain();
      osc.frequency.value = a.kind === 'appeared' ? 880 : 660;
      gain.gain.setValueAtTime(0.15, ctx.currentTime);
      gain.gain.exponentialRampToValueAtTime(0.001, ctx.currentTime + 0.4);
      osc.connect(gain).connect(ctx.destination);
      osc.start();
      osc.stop(ctx.currentTime + 0.4);
    } catch { /* no audio device: the highlight is the announcement */ }
  }

  renderList(freshId) {
    const list = $('alarm-list');
    list.replaceChildren();
    for (const a of this.open) {
      const li = document.createElement('li');
      li.dataset.alarmId = a.id;
      if (a.id === freshId) li.classList.add('fresh');
      const b = document.createElement('button');
      b.type = 'button';
      b.id = `alarm-${a.id}`;
      b.setAttribute('aria-current', String(this.selected?.id === a.id));
      const kind = document.createElement('span');
      kind.className = `kind kind-${a.kind}`;
      kind.textContent = `#${a.id} ${a.kind}`;
      const score = document.createElement('span');
      score.textContent = `score ${fmtNum(a.score)}`;
      const when = document.createElement('span');
      when.className = 'when';
      when.textContent = fmtTime(a.raised_at);
      const where = document.createElement('span');
      where.className = 'where';
      where.textContent = `${fmtNum(a.size_m)} m${a.patrol_id ? `, patrol ${a.patrol_id}` : ''}`;
      b.append(kind, score, when, where);
      b.addEventListener('click', () => this.select(a.id));
      li.appendChild(b);
      list.appendChild(li);
    }
    $('alarm-empty').hidden = this.open.length > 0;
    document.title = this.open.length ? `(${this.open.length}) patrold` : 'patrold';
  }

  onListKey(e) {
    if (e.key !== 'ArrowDown' && e.key !== 'ArrowUp') return;
    const buttons = [...$('alarm-list').querySelectorAll('button')];
    const i = buttons.indexOf(document.activeElement);
    const next = buttons[i + (e.key === 'ArrowDown' ? 1 : -1)];
    if (next) { next.focus(); e.preventDefault(); }
  }

  /** Shows one alarm (open or not): facts, evidence, acknowledgement. */
  async select(id) {
    let alarm = this.byId(id);
    try {
      alarm = await this.api.get(`/api/v1/alarms/${id}`);
    } catch (err) {
      if (!alarm) { this.message(explain(err, `Opening alarm ${id}`), 'error'); return; }
    }
    this.selected = alarm;
    for (const b of $('alarm-list').querySelectorAll('button')) {
      b.setAttribute('aria-current', String(b.id === `alarm-${id}`));
    }
    $('alarm-none').hidden = true;
    $('alarm-card').hidden = false;
    $('alarm-title').textContent = `Alarm #${alarm.id}: ${alarm.kind}`;
    $('alarm-title').style.color = kindColour(alarm.kind);
    $('ack-note').value = '';
    this.message('');
    this.renderFacts();
    this.renderAckState();
    this.loadEvidence(alarm);
    this.loadAudit(alarm);
  }

  renderFacts() {
    const a = this.selected;
    const c = Array.isArray(a.centroid) ? a.centroid.map((v) => fmtNum(v)).join(', ') : '–';
    const rows = [
      ['State', a.state], ['Kind', a.kind], ['Score', fmtNum(a.score)], ['Size', `${fmtNum(a.size_m)} m`],
      ['Centroid (map)', `${c} m`], ['Raised', fmtTime(a.raised_at)],
      ['Patrol', a.patrol_id ?? '–'], ['Region', a.region_id ?? '–'],
    ];
    if (Array.isArray(a.poses)) rows.push(['Seen from poses', a.poses.join(', ')]);
    if (a.acknowledged_by) rows.push(['Acknowledged', `${a.acknowledged_by}, ${fmtTime(a.acknowledged_at)}`]);
    if (a.note) rows.push(['Note', a.note]);
    const dl = $('alarm-facts');
    dl.replaceChildren();
    for (const [k, v] of rows) {
      const dt = document.createElement('dt');
      dt.textContent = k;
      const dd = document.createElement('dd');
      dd.textContent = String(v);
      dd.dataset.fact = k.toLowerCase();
      dl.append(dt, dd);
    }
  }

  renderAckState() {
    const a = this.selected;
    const role = this.app.session.role;
    const isOpen = a.state === 'open';
    $('ack-button').disabled = !isOpen;
    $('ack-note').disabled = !isOpen;
    $('ack-button').title = role && !roleAllows(role, 'operator')
      ? 'Acknowledging needs the operator role' : '';
  }

  /** Both crops, each in its own box; a missing one is a placeholder of the same size. */
  loadEvidence(alarm) {
    for (const which of ['current', 'reference']) {
      const box = $(`ev-${which}`);
      box.dataset.state = 'loading';
      box.replaceChildren(placeholder('Loading…'));
      this.api.blob(`/api/v1/alarms/${alarm.id}/evidence/${which}`, 'image/png')
        .then((blob) => createImageBitmap(blob))
        .then((bitmap) => {
          if (this.selected?.id !== alarm.id) return;
          const canvas = document.createElement('canvas');
          canvas.width = bitmap.width;
          canvas.height = bitmap.height;
          canvas.getContext('2d').drawImage(bitmap, 0, 0);
          canvas.setAttribute('role', 'img');
          canvas.setAttribute('aria-label', `${which} image of alarm ${alarm.id}`);
          box.replaceChildren(canvas);
          box.dataset.state = 'loaded';
        })
        .catch((err) => {
          if (this.selected?.id !== alarm.id) return;
          box.dataset.state = 'missing';
          const why = err.status === 404 ? 'No image was kept for this alarm.'
            : err.status ? explain(err, 'Loading the image') : 'The image could not be decoded.';
          box.replaceChildren(placeholder(why));
        });
    }
  }

  async loadAudit(alarm) {
    const host = $('alarm-audit');
    host.replaceChildren();
    if (!roleAllows(this.app.session.role || 'viewer', 'admin')) return;
    try {
      const page = await this.api.get('/api/v1/audit?limit=200');
      const mine = page.items.filter((e) => e.target === `alarm/${alarm.id}`);
      if (!mine.length) return;
      const p = document.createElement('p');
      p.className = 'audit';
      p.textContent = 'Audit: ' + mine.map((e) => `${fmtTime(e.at)} ${e.actor} ${e.action}`).join('; ');
      host.appendChild(p);
    } catch { /* the audit trail is a courtesy here */ }
  }

  async acknowledge() {
    const a = this.selected;
    if (!a) return;
    const note = $('ack-note').value.trim();
    $('ack-button').disabled = true;
    try {
      const updated = await this.api.post(`/api/v1/alarms/${a.id}/ack`, note ? { note } : {});
      this.selected = updated;
      this.open = this.open.filter((x) => x.id !== a.id);
      this.renderList();
      this.renderFacts();
      this.message(`Alarm #${a.id} acknowledged by ${updated.acknowledged_by} at ${fmtTime(updated.acknowledged_at)}.`, 'ok');
      this.loadAudit(updated);
    } catch (err) {
      this.message(explain(err, `Acknowledging alarm #${a.id}`), 'error');
      if (err.status === 401) this.app.session.expired();
    } finally {
      this.renderAckState();
    }
  }

  message(text, kind) {
    const m = $('ack-message');
    m.textContent = text;
    if (kind) m.dataset.kind = kind; else delete m.dataset.kind;
  }
}

function placeholder(text) {
  const p = document.createElement('p');
  p.className = 'placeholder';
  p.textContent = text;
  return p;
}
