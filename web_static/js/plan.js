// The plan: a top-down map of the model (points by height), change regions as rectangles
// that open their alarm on click, and the robot's poses as arrows. Plain 2D canvas.
import { kindColour } from './colormap.js';

export class PlanView {
  constructor(canvas, onPick) {
    this.canvas = canvas;
    this.onPick = onPick;
    this.data = { model: null, regions: [], poses: [] };
    canvas.addEventListener('click', (e) => {
      const r = this.hit(e.offsetX, e.offsetY);
      if (r) onPick(r);
    });
    canvas.addEventListener('keydown', (e) => {
      // Enter opens the region nearest the centre of the map, for keyboard users; the box
      // list of the 3D view lists every region.
      if (e.key === 'Enter' && this.data.regions.length) onPick(this.data.regions[0]);
    });
    new ResizeObserver(() => this.draw()).observe(canvas);
  }

  set(data) {
    this.data = { ...this.data, ...data };
    this.draw();
  }

  bounds() {
    const xs = [];
    const ys = [];
    const m = this.data.model;
    if (m && m.count) {
      for (let i = 0; i < m.count; i += Math.max(1, Math.floor(m.count / 5000))) {
        xs.push(m.positions[3 * i]);
        ys.push(m.positions[3 * i + 1]);
      }
    }
    for (const r of this.data.regions) { xs.push(r.center[0]); ys.push(r.center[1]); }
    for (const p of this.data.poses) { xs.push(p.x); ys.push(p.y); }
    if (!xs.length) return { x0: -5, x1: 5, y0: -5, y1: 5 };
    return { x0: Math.min(...xs) - 0.5, x1: Math.max(...xs) + 0.5, y0: Math.min(...ys) - 0.5, y1: Math.max(...ys) + 0.5 };
  }

  draw() {
    const c = this.canvas;
    const w = c.clientWidth;
    const h = c.clientHeight;
    if (!w || !h) return;
    const dpr = window.devicePixelRatio || 1;
    c.width = Math.round(w * dpr);
    c.height = Math.round(h * dpr);
    const ctx = c.getContext('2d');
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.fillStyle = '#05080b';
    ctx.fillRect(0, 0, w, h);
    const b = this.bounds();
    const scale = Math.min(w / (b.x1 - b.x0), h / (b.y1 - b.y0));
    const ox = (w - scale * (b.x1 - b.x0)) / 2;
    const oy = (h - scale * (b.y1 - b.y0)) / 2;
    this.toScreen = (x, y) => [ox + (x - b.x0) * scale, h - oy - (y - b.y0) * scale];
    this.scale = scale;

    // Grid, 1 m.
    ctx.strokeStyle = '#1c2630';
    ctx.lineWidth = 1;
    for (let x = Math.ceil(b.x0); x <= b.x1; x++) {
      const [sx] = this.toScreen(x, 0);
      ctx.beginPath(); ctx.moveTo(sx, 0); ctx.lineTo(sx, h); ctx.stroke();
    }
    for (let y = Math.ceil(b.y0); y <= b.y1; y++) {
      const [, sy] = this.toScreen(0, y);
      ctx.beginPath(); ctx.moveTo(0, sy); ctx.lineTo(w, sy); ctx.stroke();
    }

    // Model points, brighter the higher (walls stand out from the floor).
    const m = this.data.model;
    if (m && m.count) {
      for (let i = 0; i < m.count; i++) {
        const z = m.positions[3 * i + 2];
        const [sx, sy] = this.toScreen(m.positions[3 * i], m.positions[3 * i + 1]);
        const v = Math.round(60 + Math.min(1, Math.max(0, z / 2)) * 160);
        ctx.fillStyle = `rgb(${v}, ${v}, ${v})`;
        ctx.fillRect(sx, sy, 1.5, 1.5);
      }
    }

    // Each region's footprint: its oriented box seen from above (a rotated rectangle
    // when the box stands upright).
    this.drawnFootprints = {};
    for (const r of this.data.regions) {
      const [sx, sy] = this.toScreen(r.center[0], r.center[1]);
      const poly = (r.footprint?.length >= 3 ? r.footprint : [[r.center[0], r.center[1]]])
        .map(([x, y]) => this.toScreen(x, y));
      this.drawnFootprints[r.key] = poly;
      ctx.strokeStyle = kindColour(r.kind);
      ctx.lineWidth = 2;
      ctx.beginPath();
      if (poly.length >= 3) {
        poly.forEach(([px, py], i) => (i ? ctx.lineTo(px, py) : ctx.moveTo(px, py)));
        ctx.closePath();
      } else {
        ctx.rect(sx - 3, sy - 3, 6, 6);  // too small to see: a dot of 6 px
      }
      ctx.stroke();
      ctx.fillStyle = kindColour(r.kind);
      ctx.font = '12px system-ui, sans-serif';
      ctx.fillText(r.label, sx + 6, sy - 6);
    }

    for (const p of this.data.poses) {
      const [sx, sy] = this.toScreen(p.x, p.y);
      const yaw = p.yaw || 0;
      // The reference tour's poses are squares, the patrol's circles (and colours differ).
      ctx.strokeStyle = p.kind === 'patrol' ? '#facc15' : '#3b82f6';
      ctx.lineWidth = 2;
      ctx.beginPath();
      if (p.kind === 'patrol') ctx.arc(sx, sy, 4, 0, 2 * Math.PI);
      else ctx.rect(sx - 4, sy - 4, 8, 8);
      ctx.moveTo(sx, sy);
      ctx.lineTo(sx + 14 * Math.cos(yaw), sy - 14 * Math.sin(yaw));
      ctx.stroke();
    }
  }

  hit(px, py) {
    if (!this.toScreen) return null;
    let best = null;
    let bestD = 15;
    for (const r of this.data.regions) {
      const [sx, sy] = this.toScreen(r.center[0], r.center[1]);
      const d = Math.max(0, Math.hypot(px - sx, py - sy) - (Math.max(...r.size) * this.scale) / 2);
      if (d < bestD) { bestD = d; best = r; }
    }
    return best;
  }
}
