/**
 * Decoding of a binary batch frame (layout: frameTypes.ts) into the batch shape the store takes
 * from JSON (`StreamBatch`), so the store and the ring have one code path: `signals.time_s` a
 * Float64Array, the other signals Float32Arrays (NaN: not finite, which the ring stores as
 * it stores a JSON null), `min`/`max` numbers with null for NaN (or an infinity).
 *
 * The typed arrays are views on the message's ArrayBuffer (no copy): the float64 sections
 * start at a multiple of 8 by construction. A buffer that does not allow it (a view at an odd
 * offset, a big-endian host) is copied once. A malformed frame throws a `FrameError` saying
 * what is wrong; the socket counts it and goes on.
 */
import {
  type BinaryBatchHeader,
  FRAME_MAGIC,
  type BatchColumn,
  type StreamBatch,
} from "./frameTypes";

/** A binary frame that does not follow the layout. */
export class FrameError extends Error {
  override name = "FrameError";
}

const PREAMBLE_BYTES = 8; // magic + header length
const LITTLE_ENDIAN_HOST = new Uint8Array(new Uint16Array([1]).buffer)[0] === 1;
const utf8 = new TextDecoder("utf-8", { fatal: true });

function align8(n: number): number {
  return Math.ceil(n / 8) * 8;
}

function isCount(v: unknown): v is number {
  return typeof v === "number" && Number.isInteger(v) && v >= 0;
}

function isTime(v: unknown): boolean {
  return v === null || (typeof v === "number" && Number.isFinite(v));
}

function checkHeader(h: unknown): BinaryBatchHeader {
  const o = h as Partial<BinaryBatchHeader> | null;
  if (typeof o !== "object" || o === null || Array.isArray(o)) throw new FrameError("header is not a JSON object");
  if (o.type !== "batch") throw new FrameError(`header type is ${JSON.stringify(o.type)}, not "batch"`);
  if (typeof o.run_id !== "string") throw new FrameError("header has no run_id");
  for (const key of ["seq", "rows", "rows_in_batch", "stride"] as const) {
    if (!isCount(o[key])) throw new FrameError(`header ${key} is not a count: ${JSON.stringify(o[key])}`);
  }
  if (typeof o.server_time_s !== "number" || !isTime(o.pushed_time_s ?? null) || !isTime(o.newest_push_s ?? null)) {
    throw new FrameError("header times (server_time_s, pushed_time_s, newest_push_s) are not numbers");
  }
  const s = o.signals;
  if (!Array.isArray(s) || s.length === 0 || s.some((x) => typeof x !== "string") || s[0] !== "time_s") {
    throw new FrameError('header signals is not a list of names with "time_s" first');
  }
  if (new Set(s).size !== s.length) throw new FrameError("header signals names a signal twice");
  return o as BinaryBatchHeader;
}

/** Bytes the numbers of k signals over n rows take after the padded header. */
export function payloadBytes(k: number, n: number): number {
  return 16 * k + 8 * n + 4 * n * (k - 1);
}

/** A min/max as the JSON batch has it: null for NaN (and for an infinity, which JSON cannot carry). */
function nullable(v: number): number | null {
  return Number.isFinite(v) ? v : null;
}

/** A copy of `bytes` in a fresh, 8-aligned, little-endian-readable buffer. */
function ownBuffer(bytes: Uint8Array): ArrayBuffer {
  const copy = new Uint8Array(bytes.byteLength);
  copy.set(bytes);
  return copy.buffer;
}

/** float64 / float32 arrays at `offset`, read as little-endian whatever the host. */
function f64(buf: ArrayBuffer, offset: number, n: number): Float64Array {
  if (LITTLE_ENDIAN_HOST) return new Float64Array(buf, offset, n);
  const dv = new DataView(buf, offset, 8 * n);
  return Float64Array.from({ length: n }, (_, i) => dv.getFloat64(8 * i, true));
}

function f32(buf: ArrayBuffer, offset: number, n: number): Float32Array {
  if (LITTLE_ENDIAN_HOST) return new Float32Array(buf, offset, n);
  const dv = new DataView(buf, offset, 4 * n);
  return Float32Array.from({ length: n }, (_, i) => dv.getFloat32(4 * i, true));
}

/** Decode one binary batch frame; throws FrameError when it does not follow the layout. */
export function decodeBatchFrame(data: ArrayBuffer | ArrayBufferView): StreamBatch {
  let bytes =
    data instanceof ArrayBuffer ? new Uint8Array(data) : new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
  if (bytes.byteLength < PREAMBLE_BYTES) {
    throw new FrameError(`frame of ${bytes.byteLength} bytes is shorter than its ${PREAMBLE_BYTES}-byte preamble`);
  }
  const magic = String.fromCharCode(bytes[0]!, bytes[1]!, bytes[2]!, bytes[3]!);
  if (magic !== FRAME_MAGIC) throw new FrameError(`frame magic is ${JSON.stringify(magic)}, not "${FRAME_MAGIC}"`);
  if (bytes.byteOffset % 8 !== 0 || !(bytes.buffer instanceof ArrayBuffer)) bytes = new Uint8Array(ownBuffer(bytes));
  const buf = bytes.buffer as ArrayBuffer;
  const base = bytes.byteOffset;
  const headerBytes = new DataView(buf, base, PREAMBLE_BYTES).getUint32(4, true);
  if (PREAMBLE_BYTES + headerBytes > bytes.byteLength) {
    throw new FrameError(`header of ${headerBytes} bytes runs past the frame's ${bytes.byteLength} bytes`);
  }
  let header: BinaryBatchHeader;
  try {
    header = JSON.parse(utf8.decode(bytes.subarray(PREAMBLE_BYTES, PREAMBLE_BYTES + headerBytes)));
  } catch (e) {
    throw new FrameError(`header is not UTF-8 JSON (${e instanceof Error ? e.message : String(e)})`);
  }
  header = checkHeader(header);
  const k = header.signals.length;
  const n = header.rows;
  const start = align8(PREAMBLE_BYTES + headerBytes);
  const expected = start + payloadBytes(k, n);
  if (bytes.byteLength !== expected) {
    throw new FrameError(
      `frame of ${bytes.byteLength} bytes, expected ${expected} for ${k} signals x ${n} rows after a ${headerBytes}-byte header`,
    );
  }
  const lo = f64(buf, base + start, k);
  const hi = f64(buf, base + start + 8 * k, k);
  const time = f64(buf, base + start + 16 * k, n);
  let at = base + start + 16 * k + 8 * n; // the float32 columns, one after the other
  const signals: Record<string, BatchColumn> = { time_s: time };
  const min: Record<string, number | null> = {};
  const max: Record<string, number | null> = {};
  header.signals.forEach((name, i) => {
    min[name] = nullable(lo[i]!);
    max[name] = nullable(hi[i]!);
    if (i === 0) return;
    signals[name] = f32(buf, at, n);
    at += 4 * n;
  });
  const { rows: _rows, signals: _names, first_row: _first, ...fields } = header;
  return { ...fields, pushed_time_s: header.pushed_time_s ?? null, newest_push_s: header.newest_push_s ?? null, signals, min, max };
}
