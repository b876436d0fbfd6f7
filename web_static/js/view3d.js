// The 3D view: the reference model's (server-decimated) cloud in its own colours, the
// latest difference cloud coloured by spatial or colour score, change regions as boxes that
// open their alarm when clicked, and the robot's poses. Renders on demand (a camera move,
// new data), so an idle dashboard costs no GPU.
import * as THREE from '../vendor/three/three.module.js';
import { OrbitControls } from '../vendor/three/OrbitControls.js';
import { ramp, kindColour } from './colormap.js';

/** Height above which the model is cut away when looking from above, metres (map frame). */
export const CEILING_CUT_M = 2.0;

export class View3D {
  /** @param host element the canvas goes into; onPick(region) when a box is clicked */
  constructor(host, onPick) {
    this.host = host;
    this.onPick = onPick;
    this.colouring = 'spatial';
    this.cut = true;
    this.poses = [];  // as setPoses was given them, for framing a region from the robot's side
    this.regions = [];
    this.pickables = [];
    this.frameTimes = [];
    this.renderer = null;
    this.error = null;
  }

  /** Creates the WebGL context; false (and `error`) when the browser has no WebGL. */
  init() {
    try {
      // No MSAA: it made each frame 2.6x slower in software GL (Chromium's SwiftShader).
      this.renderer = new THREE.WebGLRenderer({ antialias: false });
    } catch (e) {
      this.error = `WebGL is not available in this browser (${e.message})`;
      return false;
    }
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
    this.renderer.setClearColor(0x05080b);
    this.renderer.localClippingEnabled = true;
    // The model's points above this height (the ceiling) hide the floor from above.
    this.ceiling = new THREE.Plane(new THREE.Vector3(0, 0, -1), CEILING_CUT_M);
    this.host.appendChild(this.renderer.domElement);
    this.scene = new THREE.Scene();
    this.camera = new THREE.PerspectiveCamera(55, 1, 0.05, 500);
    this.camera.up.set(0, 0, 1);  // the map frame is z-up
    this.camera.position.set(-6, -8, 7);
    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.controls.listenToKeyEvents(this.host);  // arrows pan, shift/ctrl+arrows orbit
    this.controls.addEventListener('change', () => this.requestRender());
    this.host.addEventListener('keydown', (e) => {
      if (e.key === '+' || e.key === '=') { this.controls.dollyIn(1.2); this.controls.update(); }
      else if (e.key === '-') { this.controls.dollyOut(1.2); this.controls.update(); }
    });

    this.groups = {
      model: new THREE.Group(), diff: new THREE.Group(), boxes: new THREE.Group(), poses: new THREE.Group(),
      ndt: new THREE.Group(),
    };
    for (const g of Object.values(this.groups)) this.scene.add(g);
    const grid = new THREE.GridHelper(20, 20, 0x334455, 0x1c2630);
    grid.rotation.x = Math.PI / 2;  // GridHelper lies in x-z; the floor is x-y here
    this.scene.add(grid);
    this.scene.add(new THREE.AxesHelper(1));

    // A click (not a drag) on a box opens its region's alarm.
    let down = null;
    const el = this.renderer.domElement;
    el.addEventListener('pointerdown', (e) => { down = [e.clientX, e.clientY]; });
    el.addEventListener('pointerup', (e) => {
      if (!down || Math.hypot(e.clientX - down[0], e.clientY - down[1]) > 4) return;
      const hit = this.pick(e.clientX, e.clientY);
      if (hit) this.onPick(hit);
    });
    new ResizeObserver(() => this.resize()).observe(this.host);
    this.resize();
    return true;
  }

  resize() {
    if (!this.renderer) return;
    const w = Math.max(1, this.host.clientWidth);
    const h = Math.max(1, this.host.clientHeight);
    this.renderer.setSize(w, h, false);
    this.renderer.domElement.style.width = '100%';
    this.renderer.domElement.style.height = '100%';
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.requestRender();
  }

  requestRender() {
    if (!this.renderer || this.pending) return;
    this.pending = true;
    requestAnimationFrame(() => {
      this.pending = false;
      this.render();
    });
  }

  render() {
    const t0 = performance.now();
    this.renderer.render(this.scene, this.camera);
    this.frameTimes.push(performance.now() - t0);
    if (this.frameTimes.length > 120) this.frameTimes.shift();
  }

  /**
   * Renders `frames` frames, one per animation frame, orbiting a little: the render call
   * (to gl.finish) mean and p95 in ms, and the wall time per frame (what the eye sees).
   */
  async measure(frames = 60) {
    const times = [];
    const start = performance.now();
    for (let i = 0; i < frames; i++) {
      await new Promise((r) => requestAnimationFrame(r));
      this.controls.rotateLeft(0.01);
      this.controls.update();
      const t0 = performance.now();
      this.renderer.render(this.scene, this.camera);
      this.renderer.getContext().finish();  // include the GPU (software GL) work
      times.push(performance.now() - t0);
    }
    times.sort((a, b) => a - b);
    const wallMs = (performance.now() - start) / frames;
    return { frames, mean_ms: times.reduce((s, t) => s + t, 0) / frames, p95_ms: times[Math.floor(frames * 0.95)], wall_ms: wallMs };
  }

  static clear(group) {
    for (const child of [...group.children]) {
      group.remove(child);
      child.traverse?.((o) => { if (o.geometry?.type !== 'SphereGeometry') o.geometry?.dispose(); o.material?.dispose?.(); });
    }
  }

  /** The model cloud: {positions Float32Array(3n), colours Float32Array(3n) in 0..1}. */
  setModelCloud(cloud) {
    View3D.clear(this.groups.model);
    this.modelBounds = null;
    if (!cloud || cloud.count === 0) { this.requestRender(); return; }
    const geo = new THREE.BufferGeometry();
    geo.setAttribute('position', new THREE.BufferAttribute(cloud.positions, 3));
    geo.setAttribute('color', new THREE.BufferAttribute(cloud.colours, 3));
    geo.computeBoundingBox();
    this.modelBounds = geo.boundingBox;
    const mat = new THREE.PointsMaterial({
      size: 0.04, vertexColors: true, sizeAttenuation: true, clippingPlanes: this.cut ? [this.ceiling] : [],
    });
    this.groups.model.add(new THREE.Points(geo, mat));
    this.requestRender();
  }

  /** The difference cloud: positions and per-point scores {spatial, colour} (Float32Array). */
  setDifferenceCloud(cloud) {
    this.diff = cloud;
    this.paintDifference();
  }

  setColouring(mode) {
    this.colouring = mode;
    this.paintDifference();
  }

  paintDifference() {
    View3D.clear(this.groups.diff);
    const cloud = this.diff;
    if (!cloud || cloud.count === 0) { this.requestRender(); return; }
    const scores = cloud.scores[this.colouring] || new Float32Array(cloud.count);
    const colours = new Float32Array(cloud.count * 3);
    const c = [0, 0, 0];
    for (let i = 0; i < cloud.count; i++) {
      ramp(scores[i], c);
      colours[3 * i] = c[0];
      colours[3 * i + 1] = c[1];
      colours[3 * i + 2] = c[2];
    }
    const geo = new THREE.BufferGeometry();
    geo.setAttribute('position', new THREE.BufferAttribute(cloud.positions, 3));
    geo.setAttribute('color', new THREE.BufferAttribute(colours, 3));
    const mat = new THREE.PointsMaterial({ size: 0.05, vertexColors: true, sizeAttenuation: true });
    this.groups.diff.add(new THREE.Points(geo, mat));
    this.requestRender();
  }

  /**
   * Change regions: [{key, label, kind, center [x,y,z], size [sx,sy,sz] along the box's
   * axes, quaternionWxyz (the box's rotation in the model frame)}]. Each becomes an
   * outlined, faintly filled oriented box the pointer can pick.
   */
  setRegions(regions) {
    View3D.clear(this.groups.boxes);
    this.regions = regions;
    this.pickables = [];
    for (const r of regions) {
      const colour = new THREE.Color(kindColour(r.kind));
      const geo = new THREE.BoxGeometry(...r.size.map((s) => Math.max(s, 0.05)));
      const fill = new THREE.Mesh(geo, new THREE.MeshBasicMaterial({
        color: colour, transparent: true, opacity: 0.08, depthWrite: false,
      }));
      const edges = new THREE.LineSegments(new THREE.EdgesGeometry(geo),
        new THREE.LineBasicMaterial({ color: colour }));
      const box = new THREE.Group();
      box.add(fill, edges);
      box.position.set(...r.center);
      const [qw, qx, qy, qz] = r.quaternionWxyz || [1, 0, 0, 0];
      box.quaternion.set(qx, qy, qz, qw);
      box.userData.key = r.key;
      fill.userData.region = r;
      this.pickables.push(fill);
      this.groups.boxes.add(box);
    }
    this.requestRender();
  }

  /**
   * Robot poses [{x, y, yaw, kind: 'reference'|'patrol'}] as arrows on the floor: the
   * reference tour's blue with a square base, the patrol's yellow with a round one.
   */
  setPoses(poses) {
    View3D.clear(this.groups.poses);
    this.poses = poses;
    for (const p of poses) {
      const dir = new THREE.Vector3(Math.cos(p.yaw || 0), Math.sin(p.yaw || 0), 0);
      const reference = p.kind !== 'patrol';
      const colour = reference ? 0x3b82f6 : 0xfacc15;
      const g = new THREE.Group();
      g.userData.kind = reference ? 'reference' : 'patrol';
      g.add(new THREE.ArrowHelper(dir, new THREE.Vector3(p.x, p.y, 0.05), 0.5, colour, 0.18, 0.12));
      const base = new THREE.Mesh(reference ? new THREE.PlaneGeometry(0.22, 0.22) : new THREE.CircleGeometry(0.12, 16),
        new THREE.MeshBasicMaterial({ color: colour, transparent: true, opacity: 0.6, side: THREE.DoubleSide }));
      base.position.set(p.x, p.y, 0.03);
      base.rotation.z = p.yaw || 0;
      g.add(base);
      this.groups.poses.add(g);
    }
    this.requestRender();
  }

  /** Drawn poses by kind, e.g. {reference: 4, patrol: 5} (tests). */
  poseCounts() {
    const out = { reference: 0, patrol: 0 };
    for (const g of this.groups.poses.children) out[g.userData.kind]++;
    return out;
  }

  /**
   * NDT Gaussians of GET /models/{id}/ndt as ellipsoids: the 2-sigma surface (sigma_m
   * along the axes of quaternion_wxyz) in the Gaussian's colour mean.
   */
  setEllipsoids(gaussians) {
    View3D.clear(this.groups.ndt);
    if (!this.sphere) this.sphere = new THREE.SphereGeometry(1, 12, 8);
    for (const g of gaussians) {
      const c = Array.isArray(g.colour_mean) ? new THREE.Color(g.colour_mean[0] / 255, g.colour_mean[1] / 255, g.colour_mean[2] / 255)
        : new THREE.Color(0x9ca3af);
      // Each its own material (clear() disposes them); the shared sphere is kept.
      const mesh = new THREE.Mesh(this.sphere, new THREE.MeshBasicMaterial({ color: c, transparent: true, opacity: 0.55 }));
      mesh.position.set(...g.mean);
      const [w, x, y, z] = g.quaternion_wxyz;
      mesh.quaternion.set(x, y, z, w);
      mesh.scale.set(...g.sigma_m.map((s) => Math.max(2 * s, 0.005)));
      this.groups.ndt.add(mesh);
    }
    this.requestRender();
  }

  /** Cuts the model's points above CEILING_CUT_M (on by default) or shows them all. */
  setCeilingCut(on) {
    this.cut = on;
    for (const p of this.groups.model.children) {
      p.material.clippingPlanes = on ? [this.ceiling] : [];
      p.material.needsUpdate = true;
    }
    this.requestRender();
  }

  setVisible(name, visible) {
    this.groups[name].visible = visible;
    this.requestRender();
  }

  /**
   * Puts the camera where it sees `center` from above, `radius` away; default: the model.
   * From `from` ([x, y], a place the robot stood) when given, so the camera is on the side
   * the robot saw it from, in the room, not behind the wall the region stands at.
   */
  frame(center, radius, from) {
    let c = center;
    let r = radius;
    if (!c) {
      const b = this.modelBounds || new THREE.Box3(new THREE.Vector3(-5, -5, 0), new THREE.Vector3(5, 5, 2));
      c = b.getCenter(new THREE.Vector3()).toArray();
      r = b.getSize(new THREE.Vector3()).length() / 2;
    }
    // Default: from -x -y, 1.08 r across and 0.9 r up (1.4 r away).
    let dx = -0.6 * r;
    let dy = -0.9 * r;
    let up = 0.9 * r;
    if (from) {
      const ex = from[0] - c[0];
      const ey = from[1] - c[1];
      const d = Math.hypot(ex, ey);
      if (d > 1e-3) {
        // No farther across than the robot stood: beyond it may be the other side of a wall.
        const across = Math.min(Math.hypot(dx, dy), d);
        dx = (ex / d) * across;
        dy = (ey / d) * across;
        up = Math.sqrt(Math.hypot(-0.6 * r, -0.9 * r, 0.9 * r) ** 2 - across * across);  // as far, steeper
      }
    }
    this.controls.target.set(...c);
    this.camera.position.set(c[0] + dx, c[1] + dy, c[2] + up);
    this.controls.update();
    this.requestRender();
  }

  /** The drawn robot pose nearest to `p` in the floor plane, as [x, y]; null without poses. */
  nearestPose(p) {
    let best = null;
    let bestD = Infinity;
    for (const q of this.poses) {
      const d = Math.hypot(q.x - p[0], q.y - p[1]);
      if (d < bestD) {
        bestD = d;
        best = [q.x, q.y];
      }
    }
    return best;
  }

  /**
   * Frames one region from the nearest robot pose's side, selects it (its NDT ellipsoids
   * are the ones shown) and returns it.
   */
  focus(key) {
    const r = this.regions.find((x) => x.key === key);
    if (r) {
      this.selectedKey = key;
      this.frame(r.center, Math.max(1.5, Math.max(...r.size) * 3), this.nearestPose(r.center));
    }
    return r;
  }

  pick(clientX, clientY) {
    const rect = this.renderer.domElement.getBoundingClientRect();
    const ndc = new THREE.Vector2(((clientX - rect.left) / rect.width) * 2 - 1,
      -((clientY - rect.top) / rect.height) * 2 + 1);
    const ray = new THREE.Raycaster();
    ray.setFromCamera(ndc, this.camera);
    const hits = ray.intersectObjects(this.pickables, false);
    return hits.length ? hits[0].object.userData.region : null;
  }

  /**
   * Share of the pixels in the centre third of the view that are not background (a
   * check that something is drawn, for tests and for a "nothing to show" hint).
   */
  centreCoverage() {
    this.render();  // drawn in this task, so the drawing buffer is still there to copy
    const src = this.renderer.domElement;
    const c = new OffscreenCanvas(src.width, src.height);
    const ctx = c.getContext('2d');
    ctx.drawImage(src, 0, 0);
    return litShare(ctx, src.width, src.height);
  }

  /**
   * What is drawn for a region (tests compare it with the API): the box's world position,
   * its rotation as a quaternion [w, x, y, z] and its edge lengths.
   */
  drawnBox(key) {
    const g = this.groups.boxes.children.find((b) => b.userData.key === key);
    if (!g) return null;
    g.updateMatrixWorld(true);
    const p = new THREE.Vector3();
    const q = new THREE.Quaternion();
    const s = new THREE.Vector3();
    g.matrixWorld.decompose(p, q, s);
    const params = g.children[0].geometry.parameters;
    return { centre: p.toArray(), quaternionWxyz: [q.w, q.x, q.y, q.z], size: [params.width, params.height, params.depth] };
  }

  /** Where a region's box centre is on screen, in client pixels (tests click there). */
  screenPosition(key) {
    const r = this.regions.find((x) => x.key === key);
    if (!r) return null;
    const v = new THREE.Vector3(...r.center).project(this.camera);
    const rect = this.renderer.domElement.getBoundingClientRect();
    return { x: rect.left + ((v.x + 1) / 2) * rect.width, y: rect.top + ((1 - v.y) / 2) * rect.height };
  }
}

/** Share of the centre third's pixels brighter than the background (sum of RGB > 60). */
export function litShare(ctx, width, height) {
  const d = ctx.getImageData(Math.floor(width / 3), Math.floor(height / 3),
    Math.max(1, Math.floor(width / 3)), Math.max(1, Math.floor(height / 3))).data;
  let lit = 0;
  for (let i = 0; i < d.length; i += 4) if (d[i] + d[i + 1] + d[i + 2] > 60) lit++;
  return lit / (d.length / 4);
}
