// The daemon's REST API as the dashboard uses it: bearer token from session storage,
// RFC 9457 problem documents turned into ApiError, network failures into status 0.

const TOKEN_KEY = 'patrold.token';

/** A failed request. status 0: the daemon could not be reached at all. */
export class ApiError extends Error {
  constructor(status, problem, message) {
    super(message);
    this.status = status;
    this.problem = problem || {};
  }
  get unreachable() { return this.status === 0; }
}

export class Api {
  constructor() {
    this.listeners = new Set();
  }

  /** The token lives in sessionStorage only: gone with the tab, never in localStorage. */
  get token() { return sessionStorage.getItem(TOKEN_KEY) || ''; }
  set token(value) {
    if (value) sessionStorage.setItem(TOKEN_KEY, value);
    else sessionStorage.removeItem(TOKEN_KEY);
  }

  /** `fn(ok, error)` after each request: the connection monitor listens. */
  onOutcome(fn) { this.listeners.add(fn); }

  headers(extra = {}) {
    const h = { ...extra };
    if (this.token) h.Authorization = `Bearer ${this.token}`;
    return h;
  }

  /** fetch with the token; throws ApiError for a non-2xx answer or no answer. */
  async fetch(method, path, { body, accept = 'application/json', signal } = {}) {
    const init = { method, headers: this.headers({ Accept: accept }), signal, cache: 'no-store' };
    if (body !== undefined) {
      init.headers['Content-Type'] = 'application/json';
      init.body = JSON.stringify(body);
    }
    let res;
    try {
      res = await fetch(path, init);
    } catch (e) {
      if (e.name === 'AbortError') throw e;
      const err = new ApiError(0, null, `the daemon did not answer (${e.message})`);
      this.emit(false, err);
      throw err;
    }
    this.emit(true, null);
    if (res.ok) return res;
    let problem = null;
    try { problem = await res.json(); } catch { /* not JSON: the status says enough */ }
    const detail = problem?.detail || problem?.title || res.statusText;
    throw new ApiError(res.status, problem, `${res.status}: ${detail}`);
  }

  async json(method, path, body) {
    const res = await this.fetch(method, path, { body });
    if (res.status === 204) return null;
    return res.json();
  }

  get(path) { return this.json('GET', path); }
  post(path, body) { return this.json('POST', path, body ?? {}); }

  async bytes(path, accept) {
    const res = await this.fetch('GET', path, { accept });
    return res.arrayBuffer();
  }

  async blob(path, accept) {
    const res = await this.fetch('GET', path, { accept });
    return res.blob();
  }

  emit(ok, err) { for (const fn of this.listeners) fn(ok, err); }
}

/** A readable sentence for an error an operator caused or cannot fix from here. */
export function explain(err, action) {
  if (!(err instanceof ApiError)) return `${action} failed: ${err.message}`;
  if (err.unreachable) return `${action} failed: the daemon cannot be reached; it is retried automatically.`;
  if (err.status === 401) {
    return `${action} failed: your session has expired or the token is not valid ` +
      `(${err.problem.detail || 'unauthorized'}). Sign in again with a valid token.`;
  }
  if (err.status === 403) {
    const need = err.problem.required_role || 'a higher';
    return `${action} is not allowed: it needs the ${need} role ` +
      `(${err.problem.detail || 'forbidden'}). Sign in with an ${need} token.`;
  }
  if (err.status === 503) return `${action} failed: the daemon is busy (${err.problem.detail || 'queue full'}); try again shortly.`;
  return `${action} failed: ${err.problem.detail || err.message}`;
}

export const ROLES = ['viewer', 'operator', 'admin'];
export function roleAllows(role, needed) { return ROLES.indexOf(role) >= ROLES.indexOf(needed); }
