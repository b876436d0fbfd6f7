// What the 3D view and the plan show, fetched from the public API: the model's decimated
// cloud (PLY), its reference poses, the latest detection's difference cloud and regions,
// the patrol's poses, and the alarms (a region's alarm opens from its box).
import { parsePly } from './ply.js';

/** Server-side voxel size for the model cloud, metres: a few hundred thousand points at most. */
export const MODEL_VOXEL_M = 0.04;
/** And a cap on them whatever the model's size (the server subsamples evenly beyond it). */
export const MODEL_MAX_POINTS = 300000;

function num(x) { return typeof x === 'number' && Number.isFinite(x) ? x : 0; }

/** A pose in any of the API's spellings: {x_m,y_m,yaw_rad}, {x,y,yaw}, [x,y,yaw]. */
export function pose(p, kind) {
  if (!p) return null;
  if (Array.isArray(p)) return { x: num(p[0]), y: num(p[1]), yaw: num(p[2]), kind };
  const q = p.pose || p.odometry || p.T_model_robot || p.T_map_robot || p;
  if (Array.isArray(q)) return pose(q, kind);
  if (Array.isArray(q.translation_m)) {
    // {translation_m, matrix_row_major}: the yaw of the rotation's first column.
    const m = q.matrix_row_major;
    const yaw = Array.isArray(m) && m.length === 16 ? Math.atan2(m[4], m[0]) : 0;
    return { x: num(q.translation_m[0]), y: num(q.translation_m[1]), yaw, kind };
  }
  const x = q.x_m ?? q.x;
  const y = q.y_m ?? q.y;
  if (typeof x !== 'number' || typeof y !== 'number') return null;
  return { x, y, yaw: num(q.yaw_rad ?? q.yaw), kind };
}

function poses(list, kind) {
  return (Array.isArray(list) ? list : []).map((p) => pose(p, kind)).filter(Boolean);
}

/** The cloud's positions and colours (0..1) as the 3D view and plan take them. */
export function modelCloud(ply) {
  const { count, properties: p } = ply;
  const positions = new Float32Array(count * 3);
  const colours = new Float32Array(count * 3);
  const r = p.red || p.r;
  const g = p.green || p.g;
  const b = p.blue || p.b;
  for (let i = 0; i < count; i++) {
    positions[3 * i] = p.x[i];
    positions[3 * i + 1] = p.y[i];
    positions[3 * i + 2] = p.z[i];
    colours[3 * i] = r ? r[i] / 255 : 0.7;
    colours[3 * i + 1] = g ? g[i] / 255 : 0.7;
    colours[3 * i + 2] = b ? b[i] / 255 : 0.7;
  }
  return { count, positions, colours };
}

/** A difference cloud: positions and the spatial and colour scores (0..1, NaN = none). */
export function differenceCloud(ply) {
  const { count, properties: p } = ply;
  const positions = new Float32Array(count * 3);
  for (let i = 0; i < count; i++) {
    positions[3 * i] = p.x[i];
    positions[3 * i + 1] = p.y[i];
    positions[3 * i + 2] = p.z[i];
  }
  const pickScore = (...names) => names.map((n) => p[n]).find(Boolean) || new Float32Array(count);
  return {
    count,
    positions,
    scores: {
      // core/detection: scalar_spatial and scalar_colour (NaN where not scored).
      spatial: pickScore('scalar_spatial', 'spatial_score', 'spatial'),
      colour: pickScore('scalar_colour', 'colour_score', 'colour'),
    },
  };
}

/**
 * The box of a region or alarm: GET /detections/{id}/regions' and GET /alarms' `box`
 * ({centre, half_extents, size, rotation_row_major, quaternion_wxyz}, model frame). Without
 * one (an alarm with no region), an upright cube of the alarm's size at its centroid.
 */
export function orientedBox(r) {
  const b = r.box;
  const centre = (Array.isArray(b?.centre) ? b.centre : r.centroid || [0, 0, 0]).map(num);
  let half = Array.isArray(b?.half_extents) ? b.half_extents.map(num)
    : Array.isArray(b?.size) ? b.size.map((s) => num(s) / 2) : null;
  if (!half) {
    const s = num(r.size_m) || 0.3;
    half = [s / 2, s / 2, s / 2];
  }
  // Rows of R; its columns are the box's axes (model = centre + R * local).
  let R = [1, 0, 0, 0, 1, 0, 0, 0, 1];
  if (Array.isArray(b?.rotation_row_major) && b.rotation_row_major.length === 9) {
    R = b.rotation_row_major.map(num);
  } else if (Array.isArray(b?.axes) && b.axes.length === 3) {
    R = [0, 1, 2].flatMap((row) => b.axes.map((axis) => num(axis?.[row])));
  }
  const q = Array.isArray(b?.quaternion_wxyz) && b.quaternion_wxyz.length === 4
    ? b.quaternion_wxyz.map(num) : quaternionOf(R);
  const corners = [];
  for (const sx of [-1, 1]) {
    for (const sy of [-1, 1]) {
      for (const sz of [-1, 1]) {
        const l = [sx * half[0], sy * half[1], sz * half[2]];
        corners.push([0, 1, 2].map((i) => centre[i] + R[3 * i] * l[0] + R[3 * i + 1] * l[1] + R[3 * i + 2] * l[2]));
      }
    }
  }
  return { centre, half, rotation: R, quaternionWxyz: q, corners };
}

/** The unit quaternion [w, x, y, z] of a row-major rotation matrix (Shepperd's method). */
export function quaternionOf(R) {
  const [m00, m01, m02, m10, m11, m12, m20, m21, m22] = R;
  const t = m00 + m11 + m22;
  let q;
  if (t > 0) {
    const s = 2 * Math.sqrt(1 + t);
    q = [s / 4, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s];
  } else if (m00 > m11 && m00 > m22) {
    const s = 2 * Math.sqrt(1 + m00 - m11 - m22);
    q = [(m21 - m12) / s, s / 4, (m01 + m10) / s, (m02 + m20) / s];
  } else if (m11 > m22) {
    const s = 2 * Math.sqrt(1 + m11 - m00 - m22);
    q = [(m02 - m20) / s, (m01 + m10) / s, s / 4, (m12 + m21) / s];
  } else {
    const s = 2 * Math.sqrt(1 + m22 - m00 - m11);
    q = [(m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, s / 4];
  }
  const n = Math.hypot(...q) || 1;
  const sign = q[0] < 0 ? -1 : 1;
  return q.map((c) => (sign * c) / n);
}

/** The convex hull of 2D points [[x, y], ...], counter-clockwise (monotone chain). */
export function hull2d(points) {
  const p = [...points].sort((a, b) => a[0] - b[0] || a[1] - b[1]);
  if (p.length < 3) return p;
  const cross = (o, a, b) => (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
  const lower = [];
  for (const q of p) {
    while (lower.length >= 2 && cross(lower[lower.length - 2], lower[lower.length - 1], q) <= 0) lower.pop();
    lower.push(q);
  }
  const upper = [];
  for (const q of [...p].reverse()) {
    while (upper.length >= 2 && cross(upper[upper.length - 2], upper[upper.length - 1], q) <= 0) upper.pop();
    upper.push(q);
  }
  return lower.slice(0, -1).concat(upper.slice(0, -1));
}

/** A region of GET /detections/{id}/regions, or an alarm of GET /alarms, as a box to draw. */
export function regionBox(r, alarms) {
  const box = orientedBox(r);
  const alarm = r.alarm_id !== undefined ? alarms.find((a) => a.id === r.alarm_id)
    : alarms.find((a) => a.region_id !== null && a.region_id !== undefined && a.region_id === r.id);
  const alarmId = r.alarm_id ?? alarm?.id ?? (r.state ? r.id : undefined);
  return {
    key: r.state ? `alarm-${r.id}` : `region-${r.id}`,
    label: alarmId !== undefined ? `#${alarmId} ${r.kind}` : `${r.kind}`,
    kind: r.kind,
    center: box.centre,
    size: box.half.map((h) => 2 * h),
    quaternionWxyz: box.quaternionWxyz,
    // The footprint on the floor: the hull of the corners seen from above.
    footprint: hull2d(box.corners.map((c) => [c[0], c[1]])),
    corners: box.corners,
    alarmId,
  };
}

export class SceneData {
  constructor(api) {
    this.api = api;
    this.models = [];
    this.available = true;  // false when the daemon has no pipeline routes (404 on /models)
  }

  async listModels() {
    try {
      const page = await this.api.get('/api/v1/models?limit=100');
      this.models = page.items;
      this.available = true;
    } catch (err) {
      if (err.status === 404) { this.models = []; this.available = false; return []; }
      throw err;
    }
    return this.models;
  }

  async model(id) {
    const [info, bytes] = await Promise.all([
      this.api.get(`/api/v1/models/${id}`),
      this.api.bytes(`/api/v1/models/${id}/cloud?voxel_m=${MODEL_VOXEL_M}&max_points=${MODEL_MAX_POINTS}`, 'application/vnd.ply')
        .catch((err) => { if (err.status === 404 || err.status === 409) return null; throw err; }),
    ]);
    return {
      info,
      cloud: bytes ? modelCloud(parsePly(bytes)) : null,
      // The reference tour (GET /models/{id} reference_poses), drawn apart from the patrol's.
      poses: poses(info.reference_poses, 'reference'),
    };
  }

  /**
   * A patrol (the daemon's current one, else the newest alarm's) with the poses its stops
   * were localised at and the ids of its detections that have a difference cloud.
   */
  async patrol(id) {
    if (id === undefined || id === null) return null;
    const patrol = await this.api.get(`/api/v1/patrols/${id}`);
    const detected = (Array.isArray(patrol.detections) ? patrol.detections : [])
      .filter((d) => d.outcome === 'detected').map((d) => d.id);
    const records = await Promise.all(detected.map((d) => this.api.get(`/api/v1/detections/${d}`).catch(() => null)));
    return {
      patrol,
      poses: poses(records.filter(Boolean).map((r) => r.registration?.T_model_robot), 'patrol'),
      detectionIds: detected,
    };
  }

  /** A detection's difference cloud (null when it kept none). */
  async detection(id) {
    const bytes = await this.api.bytes(`/api/v1/detections/${id}/cloud`, 'application/vnd.ply')
      .catch((err) => { if (err.status === 404) return null; throw err; });
    return { id, cloud: bytes ? differenceCloud(parsePly(bytes)) : null };
  }
}
