// The live event stream: a short-lived ticket from REST (a browser cannot put the token on
// a websocket, and a token never goes into a URL), then /api/v1/events?ticket=...&since=N,
// where N is the last sequence number seen, so a reconnect replays what was missed.

const MIN_DELAY_MS = 500;
const MAX_DELAY_MS = 10000;

export class EventStream {
  /**
   * @param api    the Api (for tickets)
   * @param onEvent(event)   each event, in sequence order, once
   * @param onState(state, detail)  'connecting' | 'live' | 'offline'
   */
  constructor(api, onEvent, onState) {
    this.api = api;
    this.onEvent = onEvent;
    this.onState = onState;
    this.lastSeq = 0;
    this.ws = null;
    this.attempt = 0;
    this.timer = null;
    this.stopped = true;
    this.connects = 0;  // for tests and the status bar: how many sockets were opened
  }

  /**
   * Starts. The first start begins after `since` (the REST snapshot's last sequence
   * number); a restart goes on from the last event seen, so nothing is skipped.
   */
  start(since) {
    this.stopped = false;
    if (this.lastSeq === 0 && since) this.lastSeq = since;
    this.connect();
  }

  stop() {
    this.stopped = true;
    clearTimeout(this.timer);
    if (this.ws) {
      this.ws.onclose = null;
      this.ws.close();
      this.ws = null;
    }
  }

  /** Reconnects now (the Retry button, or a new token). */
  reconnect() {
    if (this.ws) {
      this.ws.onclose = null;
      this.ws.close();
      this.ws = null;
    }
    clearTimeout(this.timer);
    this.attempt = 0;
    this.connect();
  }

  async connect() {
    if (this.stopped) return;
    this.onState('connecting', { attempt: this.attempt });
    let ticket;
    try {
      ticket = await this.api.post('/api/v1/events/tickets');
    } catch (err) {
      this.retry(err);
      return;
    }
    if (this.stopped) return;
    const proto = location.protocol === 'https:' ? 'wss:' : 'ws:';
    const since = this.lastSeq > 0 ? `&since=${this.lastSeq}` : '';
    const ws = new WebSocket(`${proto}//${location.host}${ticket.url}${since}`);
    this.ws = ws;
    ws.onopen = () => {
      this.attempt = 0;
      this.connects += 1;
      this.onState('live', { since: this.lastSeq });
    };
    ws.onmessage = (msg) => {
      let event;
      try { event = JSON.parse(msg.data); } catch { return; }
      if (typeof event.seq !== 'number' || event.seq <= this.lastSeq) return;  // replay overlap
      this.lastSeq = event.seq;
      this.onEvent(event);
    };
    ws.onerror = () => { /* onclose follows and says what to do */ };
    ws.onclose = (ev) => {
      if (this.ws === ws) this.ws = null;
      this.retry(new Error(ev.reason || `websocket closed (${ev.code})`));
    };
  }

  retry(err) {
    if (this.stopped) return;
    const delay = Math.min(MAX_DELAY_MS, MIN_DELAY_MS * 2 ** this.attempt);
    this.attempt += 1;
    this.onState('offline', { error: err, retryInMs: delay, attempt: this.attempt });
    clearTimeout(this.timer);
    this.timer = setTimeout(() => this.connect(), delay);
  }
}
