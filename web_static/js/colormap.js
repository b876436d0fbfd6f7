// One colour ramp for scores in [0, 1], shared by the 3D view, the plan and the legend:
// dark blue (no difference) through teal and yellow to red (changed), readable on black.

const STOPS = [
  [0.0, [0.17, 0.2, 0.55]],
  [0.35, [0.13, 0.56, 0.55]],
  [0.6, [0.55, 0.8, 0.25]],
  [0.8, [0.99, 0.85, 0.15]],
  [1.0, [0.95, 0.15, 0.1]],
];

/** RGB in 0..1 for a score in 0..1 (clamped; NaN counts as 0). */
export function ramp(score, out = [0, 0, 0]) {
  const s = Number.isFinite(score) ? Math.min(1, Math.max(0, score)) : 0;
  for (let i = 1; i < STOPS.length; i++) {
    const [t1, c1] = STOPS[i];
    if (s <= t1) {
      const [t0, c0] = STOPS[i - 1];
      const f = (s - t0) / (t1 - t0);
      out[0] = c0[0] + f * (c1[0] - c0[0]);
      out[1] = c0[1] + f * (c1[1] - c0[1]);
      out[2] = c0[2] + f * (c1[2] - c0[2]);
      return out;
    }
  }
  return out;
}

export function cssColour(score) {
  const [r, g, b] = ramp(score);
  return `rgb(${Math.round(r * 255)}, ${Math.round(g * 255)}, ${Math.round(b * 255)})`;
}

/** Paints the ramp left (0) to right (1) across a canvas. */
export function paintLegend(canvas) {
  const ctx = canvas.getContext('2d');
  for (let x = 0; x < canvas.width; x++) {
    ctx.fillStyle = cssColour(x / (canvas.width - 1));
    ctx.fillRect(x, 0, 1, canvas.height);
  }
}

export const KIND_COLOURS = { appeared: '#ff7b72', disappeared: '#79c0ff', colour: '#d2a8ff' };
export function kindColour(kind) { return KIND_COLOURS[kind] || '#e6edf3'; }
