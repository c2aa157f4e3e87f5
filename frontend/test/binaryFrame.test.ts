import { describe, expect, it } from "vitest";
import { decodeBatchFrame, FrameError, payloadBytes } from "../src/live/binaryFrame";
import { frameBytes, frameJson } from "./liveFixture";

/** A frame built to the contract's layout from a header and its numbers. */
function frame(header: object, mins: number[], maxs: number[], time: number[], others: number[][]): ArrayBuffer {
  const head = new TextEncoder().encode(JSON.stringify(header));
  const start = Math.ceil((8 + head.length) / 8) * 8;
  const k = mins.length;
  const n = time.length;
  const buf = new ArrayBuffer(start + payloadBytes(k, n));
  const u8 = new Uint8Array(buf);
  u8.set(new TextEncoder().encode("HLB1"), 0);
  new DataView(buf).setUint32(4, head.length, true);
  u8.set(head, 8);
  const dv = new DataView(buf);
  let at = start;
  for (const v of [...mins, ...maxs, ...time]) {
    dv.setFloat64(at, v, true);
    at += 8;
  }
  for (const col of others)
    for (const v of col) {
      dv.setFloat32(at, v, true);
      at += 4;
    }
  return buf;
}

const HEADER = {
  type: "batch",
  run_id: "r1",
  seq: 3,
  server_time_s: 1000.5,
  pushed_time_s: 1000.4,
  newest_push_s: 1000.45,
  rows_in_batch: 10,
  stride: 5,
  rows: 2,
  signals: ["time_s", "torque_measured_Nm"],
};
const GOOD = () => frame(HEADER, [0.1, -12.5], [0.11, 40.25], [0.1, 0.105], [[-12.5, Number.NaN]]);

describe("binary batch frame: the fixture tick, against the same tick as JSON", () => {
  const json = frameJson();
  const bytes = frameBytes();
  const batch = decodeBatchFrame(bytes);

  it("has the JSON batch's fields", () => {
    for (const key of ["type", "run_id", "seq", "server_time_s", "pushed_time_s", "newest_push_s", "rows_in_batch", "stride"] as const) {
      expect(batch[key], key).toBe(json[key]);
    }
    expect(Object.keys(batch.signals).sort()).toEqual(Object.keys(json.signals).sort());
    expect(Object.keys(batch.signals)[0]).toBe("time_s");
  });

  it("time_s and min/max exactly, the other columns as float32 of the JSON values (NaN for null)", () => {
    const time = batch.signals.time_s!;
    expect(time).toBeInstanceOf(Float64Array);
    expect(Array.from(time)).toEqual(json.signals.time_s);
    expect(batch.min).toEqual(json.min);
    expect(batch.max).toEqual(json.max);
    for (const [name, values] of Object.entries(json.signals)) {
      if (name === "time_s") continue;
      const got = batch.signals[name]!;
      expect(got, name).toBeInstanceOf(Float32Array);
      expect(got.length, name).toBe(values.length);
      values.forEach((v, i) => {
        if (v === null) expect(Number.isNaN(got[i]), `${name}[${i}] null`).toBe(true);
        else expect(got[i], `${name}[${i}]`).toBe(Math.fround(v));
      });
    }
    expect(time.length).toBeGreaterThan(0);
  });

  it("reads the columns in place (views on the message's buffer, no copy)", () => {
    expect((batch.signals.time_s as Float64Array).buffer).toBe(bytes);
    const other = Object.keys(batch.signals).find((n) => n !== "time_s")!;
    expect((batch.signals[other] as Float32Array).buffer).toBe(bytes);
  });

  it("decodes the same from a view at an offset that is not 8-aligned (copied once)", () => {
    const src = new Uint8Array(bytes);
    const shifted = new Uint8Array(src.length + 3);
    shifted.set(src, 3);
    const again = decodeBatchFrame(shifted.subarray(3));
    expect(Array.from(again.signals.time_s!)).toEqual(Array.from(batch.signals.time_s!));
    expect(again.max).toEqual(batch.max);
  });
});

describe("binary batch frame: layout", () => {
  it("reads a frame built to the layout (NaN min/max -> null, non-finite values NaN)", () => {
    const b = decodeBatchFrame(frame(HEADER, [0.1, Number.NaN], [0.11, Number.NaN], [0.1, 0.105], [[-12.5, Number.NaN]]));
    expect(b.min).toEqual({ time_s: 0.1, torque_measured_Nm: null });
    expect(Array.from(b.signals.time_s!)).toEqual([0.1, 0.105]);
    expect(b.signals.torque_measured_Nm![0]).toBe(-12.5);
    expect(Number.isNaN(b.signals.torque_measured_Nm![1])).toBe(true);
    expect("rows" in b).toBe(false);
  });

  it("keeps the gateway's health of the header", () => {
    const gateway = { name: "gateway-2", rate_hz: 14.9, nominal_rate_hz: 30, degraded: true, reason: "behind: merging ticks" };
    const b = decodeBatchFrame(frame({ ...HEADER, gateway }, [0, 0], [0, 0], [0.1, 0.2], [[1, 2]]));
    expect(b.gateway).toEqual(gateway);
  });

  it("an empty batch (no strided rows) is a valid frame", () => {
    const b = decodeBatchFrame(frame({ ...HEADER, rows: 0 }, [0.1, 1], [0.1, 1], [], [[]]));
    expect(b.signals.time_s!.length).toBe(0);
  });
});

describe("binary batch frame: malformed frames are FrameErrors that say what is wrong", () => {
  const cases: [string, () => ArrayBuffer | Uint8Array, RegExp][] = [
    ["shorter than the preamble", () => new Uint8Array([72, 76, 66]), /shorter than its 8-byte preamble/],
    ["wrong magic", () => {
      const b = new Uint8Array(GOOD().slice(0));
      b[3] = 50; // "HLB2"
      return b;
    }, /magic is "HLB2"/],
    ["header longer than the frame", () => {
      const b = GOOD();
      new DataView(b).setUint32(4, 1 << 20, true);
      return b;
    }, /runs past the frame/],
    ["truncated numbers", () => GOOD().slice(0, GOOD().byteLength - 4), /expected \d+ for 2 signals x 2 rows/],
    ["a byte too many", () => {
      const g = new Uint8Array(GOOD());
      const b = new Uint8Array(g.length + 1);
      b.set(g);
      return b;
    }, /expected/],
    ["header not JSON", () => {
      const b = new Uint8Array(GOOD());
      b[8] = 0x7d; // "}" first
      return b;
    }, /not UTF-8 JSON/],
    ["time_s not first", () => frame({ ...HEADER, signals: ["torque_measured_Nm", "time_s"] }, [0, 0], [0, 0], [0, 0], [[0, 0]]), /"time_s" first/],
    ["not a batch", () => frame({ ...HEADER, type: "state" }, [0, 0], [0, 0], [0, 0], [[0, 0]]), /not "batch"/],
    ["rows not a count", () => frame({ ...HEADER, rows: -1 }, [0, 0], [0, 0], [], [[]]), /rows is not a count/],
  ];
  for (const [what, make, msg] of cases) {
    it(what, () => {
      expect(() => decodeBatchFrame(make())).toThrow(FrameError);
      expect(() => decodeBatchFrame(make())).toThrow(msg);
    });
  }
});
