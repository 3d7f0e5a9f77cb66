// Decoder of the binary sample frames (layout documented in hardware/station/frames.py):
// a 20-byte little-endian header <BBHIIII — version u8, flags u8 (bit 0 LOG, bit 1 F64),
// column count C u16, run id u32, seq u32, first sample index u32, sample count N u32 —
// then C columns of N float32 (float64 when F64), column-major.

export const FORMAT_VERSION = 1;
export const HEADER_SIZE = 20;
export const FLAG_LOG = 0x01;
export const FLAG_F64 = 0x02;
export const MAX_COLUMNS = 64;

const LITTLE_ENDIAN = new Uint8Array(new Uint16Array([1]).buffer)[0] === 1;

export class FrameError extends Error {}

/**
 * @param {ArrayBuffer} buffer one binary websocket message
 * @returns {{runId: number, seq: number, firstIndex: number, n: number, isLog: boolean,
 *            columns: (Float32Array|Float64Array)[]}}
 */
export function decodeFrame(buffer) {
  if (buffer.byteLength < HEADER_SIZE) {
    throw new FrameError(`frame of ${buffer.byteLength} bytes is shorter than its header`);
  }
  const view = new DataView(buffer);
  const version = view.getUint8(0);
  const flags = view.getUint8(1);
  const nCols = view.getUint16(2, true);
  const runId = view.getUint32(4, true);
  const seq = view.getUint32(8, true);
  const firstIndex = view.getUint32(12, true);
  const n = view.getUint32(16, true);
  if (version !== FORMAT_VERSION) throw new FrameError(`unsupported frame version ${version}`);
  if (nCols > MAX_COLUMNS) throw new FrameError(`frame claims ${nCols} columns`);
  const f64 = (flags & FLAG_F64) !== 0;
  const width = f64 ? 8 : 4;
  if (buffer.byteLength !== HEADER_SIZE + nCols * n * width) {
    throw new FrameError("frame length does not match its header");
  }
  const columns = [];
  for (let c = 0; c < nCols; c++) {
    const offset = HEADER_SIZE + c * n * width;
    columns.push(readColumn(buffer, view, offset, n, f64));
  }
  return { runId, seq, firstIndex, n, isLog: (flags & FLAG_LOG) !== 0, columns };
}

function readColumn(buffer, view, offset, n, f64) {
  if (LITTLE_ENDIAN) {
    // Float32 columns start at 20 + 4k: aligned, so a view is enough. Float64 columns are not
    // 8-aligned (the header is 20 bytes): copy those.
    if (!f64) return new Float32Array(buffer, offset, n);
    return new Float64Array(buffer.slice(offset, offset + n * 8));
  }
  const out = f64 ? new Float64Array(n) : new Float32Array(n);
  for (let i = 0; i < n; i++) {
    out[i] = f64 ? view.getFloat64(offset + i * 8, true) : view.getFloat32(offset + i * 4, true);
  }
  return out;
}
