// Who the dashboard is signed in as (GET /api/v1/whoami), so controls a role may not use
// are disabled up front; the daemon still decides, and a 403 is explained. The token
// itself stays in sessionStorage (Api.token).
import { ApiError } from './api.js';

export class Session {
  constructor(api, onChange) {
    this.api = api;
    this.onChange = onChange;
    this.role = null;       // 'viewer' | 'operator' | 'admin' | null (not signed in)
    this.name = null;
    this.anonymous = false;
    this.error = null;      // why the last sign-in failed
  }

  /** Reads the principal of the current token (or of no token); throws when unreachable. */
  async probe() {
    try {
      const me = await this.api.get('/api/v1/whoami');
      this.error = null;
      this.set(me.role, me.name, Boolean(me.anonymous));
    } catch (err) {
      if (err instanceof ApiError && err.status === 401) {
        this.error = this.api.token ? (err.problem.detail || 'the token was refused') : null;
        this.set(null, null, false);
        return;
      }
      throw err;
    }
  }

  set(role, name, anonymous) {
    this.role = role;
    this.name = name;
    this.anonymous = anonymous;
    this.onChange(this);
  }

  /** A 401 during use: the token expired or was revoked. */
  expired() {
    this.error = 'the session expired or the token was revoked';
    this.api.token = '';
    this.set(null, null, false);
  }
}
