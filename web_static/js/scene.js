// What the 3D view and the plan show, fetched from the public API: the model's decimated
// cloud (PLY), its reference poses, the latest detection's difference cloud and regions,
// the patrol's poses, and the alarms (a region's alarm opens from its box).
import { parsePly } from './ply.js';

/** Server-side voxel size for the model cloud, metres: a few hundred thousand points at most. */
export const MODEL_VOXEL_M = 0.04;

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
 * A region of GET /detections/{id}/regions ({centroid, box: {centre, axes, size}}), or an
 * alarm ({centroid, size_m}), as a box.
 */
export function regionBox(r, alarms) {
  const centre = r.box?.centre || r.centroid || [0, 0, 0];
  let size = r.box?.size;
  if (!Array.isArray(size)) {
    const s = num(r.size_m) || 0.3;
    size = [s, s, s];
  }
  const alarm = r.alarm_id !== undefined ? alarms.find((a) => a.id === r.alarm_id)
    : alarms.find((a) => a.region_id !== null && a.region_id !== undefined && a.region_id === r.id);
  const alarmId = r.alarm_id ?? alarm?.id ?? (r.state ? r.id : undefined);
  return {
    key: r.state ? `alarm-${r.id}` : `region-${r.id}`,
    label: alarmId !== undefined ? `#${alarmId} ${r.kind}` : `${r.kind}`,
    kind: r.kind,
    center: centre.map(num),
    size: size.map(num),
    // The box's first axis, in the floor plane.
    yaw: Array.isArray(r.box?.axes?.[0]) ? Math.atan2(num(r.box.axes[0][1]), num(r.box.axes[0][0])) : 0,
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
      this.api.bytes(`/api/v1/models/${id}/cloud?voxel_m=${MODEL_VOXEL_M}`, 'application/vnd.ply')
        .catch((err) => { if (err.status === 404 || err.status === 409) return null; throw err; }),
    ]);
    return {
      info,
      cloud: bytes ? modelCloud(parsePly(bytes)) : null,
      poses: poses(info.poses, 'reference'),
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
