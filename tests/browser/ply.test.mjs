// The dashboard's PLY reader and colour ramp, in Node (no browser): the same modules the
// page imports.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { parsePly } from '../../web_static/js/ply.js';
import { ramp } from '../../web_static/js/colormap.js';
import { hull2d, orientedBox, quaternionOf } from '../../web_static/js/scene.js';

function ply(header, vertices) {
  const head = new TextEncoder().encode(header);
  const stride = 3 * 4 + 3 + 4;
  const buf = new ArrayBuffer(head.length + stride * vertices.length);
  new Uint8Array(buf).set(head);
  const v = new DataView(buf);
  let o = head.length;
  for (const [x, y, z, r, g, b, s] of vertices) {
    v.setFloat32(o, x, true); v.setFloat32(o + 4, y, true); v.setFloat32(o + 8, z, true);
    v.setUint8(o + 12, r); v.setUint8(o + 13, g); v.setUint8(o + 14, b);
    v.setFloat32(o + 15, s, true);
    o += stride;
  }
  return buf;
}

const HEADER = (n) => `ply\nformat binary_little_endian 1.0\ncomment patrold\nelement vertex ${n}\n` +
  'property float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\n' +
  'property uchar blue\nproperty float spatial_score\nend_header\n';

test('reads every vertex property of a binary little-endian PLY', () => {
  const out = parsePly(ply(HEADER(2), [[1.5, -2, 0.25, 255, 0, 10, 0.75], [0, 0, 3, 1, 2, 3, 0]]));
  assert.equal(out.count, 2);
  assert.deepEqual([...out.properties.x], [1.5, 0]);
  assert.deepEqual([...out.properties.y], [-2, 0]);
  assert.deepEqual([...out.properties.red], [255, 1]);
  assert.deepEqual([...out.properties.blue], [10, 3]);
  assert.deepEqual([...out.properties.spatial_score], [0.75, 0]);  // exact in float32
});

test('a truncated or ASCII PLY is refused with a message saying why', () => {
  const full = ply(HEADER(3), [[0, 0, 0, 0, 0, 0, 0], [1, 1, 1, 1, 1, 1, 1]]);  // header says 3
  assert.throws(() => parsePly(full), /truncated: 3 vertices/);
  const ascii = new TextEncoder().encode('ply\nformat ascii 1.0\nelement vertex 0\nend_header\n').buffer;
  assert.throws(() => parsePly(ascii), /not binary_little_endian/);
  assert.throws(() => parsePly(new TextEncoder().encode('solid stl').buffer), /not a PLY/);
});

test('the colour ramp runs from blue (same) to red (changed) and clamps', () => {
  const [r0, , b0] = ramp(0);
  const [r1, , b1] = ramp(1);
  assert.ok(b0 > r0 && r1 > b1);
  assert.deepEqual(ramp(-3), ramp(0));
  assert.deepEqual(ramp(7), ramp(1));
  assert.deepEqual(ramp(NaN), ramp(0));
});

test('a region\'s box: the rotation matrix\'s quaternion, corners and footprint', () => {
  const [a, b] = [0.7, -0.3];  // Rz(a) * Ry(b)
  const [ca, sa, cb, sb] = [Math.cos(a), Math.sin(a), Math.cos(b), Math.sin(b)];
  const R = [ca * cb, -sa, ca * sb, sa * cb, ca, sa * sb, -sb, 0, cb];
  const q = quaternionOf(R);
  const expected = [Math.cos(a / 2) * Math.cos(b / 2), -Math.sin(a / 2) * Math.sin(b / 2),
    Math.cos(a / 2) * Math.sin(b / 2), Math.sin(a / 2) * Math.cos(b / 2)];
  q.forEach((v, i) => assert.ok(Math.abs(v - expected[i]) < 1e-12, `q[${i}] ${v} vs ${expected[i]}`));
  // Near a half turn the trace is negative: the other branches, w >= 0 all the same.
  const half = quaternionOf([-1, 0, 0, 0, -1, 0, 0, 0, 1]);
  half.forEach((v, i) => assert.ok(Math.abs(v - [0, 0, 0, 1][i]) < 1e-12));
  // Without quaternion_wxyz (an older region), the box's axes give it.
  const box = orientedBox({ box: { centre: [1, 2, 3], size: [2, 1, 0.5], axes: [[ca, sa, 0], [-sa, ca, 0], [0, 0, 1]] } });
  assert.ok(Math.abs(box.quaternionWxyz[3] - Math.sin(a / 2)) < 1e-12);
  assert.equal(box.corners.length, 8);
  assert.ok(box.corners.every((c) => Math.abs(Math.abs(c[2] - 3) - 0.25) < 1e-12));
  // Upright: the footprint is the rotated rectangle, 4 of the 8 corners.
  const hull = hull2d(box.corners.map((c) => [c[0], c[1]]));
  assert.equal(hull.length, 4);
  assert.deepEqual(hull2d([[0, 0], [2, 0], [1, 1], [2, 2], [0, 2]]), [[0, 0], [2, 0], [2, 2], [0, 2]]);
});
