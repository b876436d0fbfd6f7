// The status bar: daemon health, devices, the current job with its progress, the patrol and
// its pose count, open alarms. A REST snapshot at start and after each reconnect; events
// (job.*, patrol.*, detection.finished, alarm.*, hardware.*) keep it current in between.

const $ = (id) => document.getElementById(id);

function chip(el, text, state) {
  el.textContent = text;
  el.dataset.state = state;
}

export class StatusBar {
  constructor() {
    this.jobs = new Map();  // running or queued jobs by id: {kind, state, progress}
    this.patrol = null;     // {id, poses}
    this.openAlarms = null;
  }

  setDaemon(state, text) { chip($('st-daemon'), `daemon: ${text}`, state); }
  setStream(state, text) { chip($('st-stream'), `events: ${text}`, state); }

  /** GET /api/v1/status as it is. */
  applySnapshot(s) {
    // starting | ready | stopping (daemon/service/operations)
    this.setDaemon(s.state === 'ready' || !s.state ? 'ok' : 'warn', s.state || 'up');
    const devices = $('st-devices');
    devices.replaceChildren();
    const list = Array.isArray(s.hardware?.devices) ? s.hardware.devices : [];
    for (const d of list) {
      const name = d.name || d.device || d.kind || 'device';
      const state = d.state || (d.available === false ? (d.error || 'unavailable') : 'ok');
      const el = document.createElement('span');
      el.className = 'chip';
      el.dataset.device = name;
      chip(el, `${name}: ${state}`, /^(ok|ready|idle|available|up)$/.test(state) ? 'ok' : 'bad');
      devices.appendChild(el);
    }
    if (list.length === 0 && s.hardware) {
      const el = document.createElement('span');
      el.className = 'chip';
      chip(el, `hardware: ${s.hardware.mode || '?'}${s.hardware.acquisition ? ` (${s.hardware.acquisition})` : ''}`, 'warn');
      devices.appendChild(el);
    }
    if (s.alarms) this.setOpenAlarms(s.alarms.open);
    if (Array.isArray(s.jobs?.active)) {
      this.jobs.clear();
      for (const j of s.jobs.active) this.jobs.set(j.id ?? j.job_id, j);
    }
    this.patrol = s.patrol ? normalisePatrol(s.patrol) : null;
    this.renderJob();
    this.renderPatrol();
  }

  setOpenAlarms(n) {
    this.openAlarms = n;
    chip($('st-alarms'), `alarms: ${n} open`, n > 0 ? 'bad' : 'ok');
  }

  /** One event from the stream. */
  applyEvent(e) {
    const d = e.data || {};
    if (e.type.startsWith('job.')) {
      const id = d.job_id;
      if (e.type === 'job.finished' || ['succeeded', 'failed', 'cancelled'].includes(d.state)) this.jobs.delete(id);
      else this.jobs.set(id, { kind: d.kind, state: d.state, progress: d.progress ?? 0 });
      this.renderJob();
    } else if (e.type === 'patrol.started') {
      this.patrol = { id: d.patrol_id, poses: 0, state: 'running' };
      this.renderPatrol();
    } else if (e.type.startsWith('patrol.')) {
      if (this.patrol && this.patrol.id === d.patrol_id) {
        this.patrol.state = e.type.slice('patrol.'.length);
        if (['finished', 'cancelled', 'failed'].includes(this.patrol.state)) this.patrol.done = true;
      }
      this.renderPatrol();
    } else if (e.type === 'detection.finished') {
      // A stop's detection has its scan; the patrol's fused regions (at finish) have none.
      if (this.patrol && d.scan_id && (d.patrol_id === undefined || d.patrol_id === this.patrol.id)) this.patrol.poses += 1;
      this.renderPatrol();
    } else if (e.type === 'alarm.raised' && this.openAlarms !== null) {
      this.setOpenAlarms(this.openAlarms + 1);
    } else if (e.type === 'alarm.acknowledged' && this.openAlarms !== null) {
      this.setOpenAlarms(Math.max(0, this.openAlarms - 1));
    } else if (e.type === 'hardware.fault' || e.type === 'hardware.recovered') {
      const name = d.device || 'device';
      let el = document.querySelector(`#st-devices [data-device="${CSS.escape(name)}"]`);
      if (!el) {
        el = document.createElement('span');
        el.className = 'chip';
        el.dataset.device = name;
        $('st-devices').appendChild(el);
      }
      chip(el, `${name}: ${e.type === 'hardware.fault' ? (d.error || 'fault') : 'ok'}`,
        e.type === 'hardware.fault' ? 'bad' : 'ok');
    }
  }

  renderJob() {
    const label = $('st-job-label');
    const bar = $('st-job-progress');
    const running = [...this.jobs.values()].find((j) => j.state === 'running') || [...this.jobs.values()][0];
    if (!running) {
      label.textContent = 'no job running';
      bar.hidden = true;
      return;
    }
    const queued = this.jobs.size - 1;
    label.textContent = `${running.kind || 'job'} ${running.state}${queued > 0 ? ` (+${queued} queued)` : ''}`;
    bar.hidden = false;
    bar.value = running.progress || 0;
    bar.setAttribute('aria-label', `${running.kind} progress`);
    bar.title = `${Math.round((running.progress || 0) * 100)} %`;
  }

  renderPatrol() {
    const el = $('st-patrol');
    const p = this.patrol;
    if (!p) { chip(el, 'no patrol', 'unknown'); return; }
    chip(el, `patrol ${p.id}: ${p.state || 'running'}, ${p.poses} pose${p.poses === 1 ? '' : 's'}`,
      p.done ? 'unknown' : 'warn');
  }
}

/** A patrol as /status or /patrols/{id} gives it, reduced to what the bar shows. */
export function normalisePatrol(p) {
  const poses = p.stops ?? (Array.isArray(p.detections) ? p.detections.length : 0);
  return { id: p.id ?? p.patrol_id, model_id: p.model_id, state: p.state, poses: typeof poses === 'number' ? poses : 0 };
}
