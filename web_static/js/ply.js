// Binary little-endian PLY, as patrold writes clouds (x y z red green blue and, for a
// difference cloud, score properties): each vertex property as its own typed array.

const TYPES = {
  char: ['getInt8', 1], int8: ['getInt8', 1], uchar: ['getUint8', 1], uint8: ['getUint8', 1],
  short: ['getInt16', 2], int16: ['getInt16', 2], ushort: ['getUint16', 2], uint16: ['getUint16', 2],
  int: ['getInt32', 4], int32: ['getInt32', 4], uint: ['getUint32', 4], uint32: ['getUint32', 4],
  float: ['getFloat32', 4], float32: ['getFloat32', 4], double: ['getFloat64', 8], float64: ['getFloat64', 8],
};

/**
 * @param {ArrayBuffer} buffer
 * @returns {{count: number, properties: Object<string, Float32Array>}} the vertex element
 * @throws Error naming what is wrong when the file is not a PLY this reader handles
 */
export function parsePly(buffer) {
  const bytes = new Uint8Array(buffer);
  const marker = 'end_header\n';
  let headerEnd = -1;
  const limit = Math.min(bytes.length, 65536);
  let text = '';
  for (let i = 0; i < limit; i++) {
    text += String.fromCharCode(bytes[i]);
    if (bytes[i] === 10 && text.endsWith(marker)) { headerEnd = i + 1; break; }
  }
  if (!text.startsWith('ply\n') || headerEnd < 0) throw new Error('not a PLY file (no ply/end_header)');
  const lines = text.split('\n').map((l) => l.trim()).filter(Boolean);
  const format = lines.find((l) => l.startsWith('format '));
  if (!format || !format.includes('binary_little_endian')) {
    throw new Error(`PLY format '${format}' is not binary_little_endian`);
  }
  // Elements in order, with their properties; only "vertex" is returned, but elements
  // before it have to be skipped by size.
  const elements = [];
  for (const line of lines) {
    const parts = line.split(/\s+/);
    if (parts[0] === 'element') elements.push({ name: parts[1], count: Number(parts[2]), props: [] });
    else if (parts[0] === 'property') {
      const el = elements[elements.length - 1];
      if (!el) throw new Error('PLY property before any element');
      if (parts[1] === 'list') throw new Error(`PLY list property '${parts[4]}' in ${el.name} is not supported`);
      if (!TYPES[parts[1]]) throw new Error(`PLY property type '${parts[1]}' is unknown`);
      el.props.push({ name: parts[2], type: parts[1] });
    }
  }
  const view = new DataView(buffer);
  let offset = headerEnd;
  for (const el of elements) {
    const stride = el.props.reduce((s, p) => s + TYPES[p.type][1], 0);
    if (el.name !== 'vertex') { offset += stride * el.count; continue; }
    if (offset + stride * el.count > buffer.byteLength) {
      throw new Error(`PLY is truncated: ${el.count} vertices need ${stride * el.count} bytes`);
    }
    const properties = {};
    const readers = el.props.map((p) => {
      const arr = new Float32Array(el.count);
      properties[p.name] = arr;
      const [fn, size] = TYPES[p.type];
      return { arr, fn, size };
    });
    for (let i = 0; i < el.count; i++) {
      for (const r of readers) {
        r.arr[i] = view[r.fn](offset, true);
        offset += r.size;
      }
    }
    return { count: el.count, properties };
  }
  return { count: 0, properties: {} };
}
