import { describe, expect, it } from "vitest";
import { RingBuffer } from "../src/live/ring";

const arr = (a: Float64Array) => Array.from(a);

describe("RingBuffer", () => {
  it("keeps samples in order before it is full", () => {
    const r = new RingBuffer(["time_s", "y"], 4);
    r.push([0, 10]);
    r.push([1, 11]);
    expect(r.length).toBe(2);
    expect(r.toAligned().map(arr)).toEqual([
      [0, 1],
      [10, 11],
    ]);
  });

  it("overwrites the oldest samples when it wraps around", () => {
    const r = new RingBuffer(["time_s", "y"], 3);
    for (let i = 0; i < 7; i++) r.push([i, 100 + i]);
    expect(r.length).toBe(3);
    expect(r.span()).toEqual([4, 6]);
    const [t, y] = r.toAligned();
    expect(arr(t!)).toEqual([4, 5, 6]);
    expect(arr(y!)).toEqual([104, 105, 106]);
    expect(t).toBeInstanceOf(Float64Array);
  });

  it("pushes column-major batches across the wrap point, keeping only the newest", () => {
    const r = new RingBuffer(["time_s", "a", "b"], 5);
    r.pushColumns([[0, 1, 2], [0, 1, 2], [5, 5, 5]]);
    r.pushColumns([[3, 4, 5, 6], [3, 4, 5, 6], undefined]); // b missing -> NaN
    expect(arr(r.column(0))).toEqual([2, 3, 4, 5, 6]);
    expect(arr(r.column(2)).map((v) => (Number.isNaN(v) ? "nan" : v))).toEqual([5, "nan", "nan", "nan", "nan"]);
    r.pushColumns([[10, 11, 12, 13, 14, 15, 16], [1, 2, 3, 4, 5, 6, 7], null as never]);
    expect(arr(r.column(0))).toEqual([12, 13, 14, 15, 16]);
  });

  it("null values become NaN (a gap for the plot)", () => {
    const r = new RingBuffer(["time_s", "y"], 4);
    r.pushColumns([[0, 1], [null, 2]]);
    expect(Number.isNaN(r.get(1, 0))).toBe(true);
    expect(r.get(1, 1)).toBe(2);
  });

  it("finds a time window by binary search over the wrapped storage", () => {
    const r = new RingBuffer(["time_s"], 8);
    for (let i = 0; i < 13; i++) r.push([i * 0.5]); // holds 2.5 .. 6.0
    expect(r.span()).toEqual([2.5, 6]);
    const [s, e] = r.window(3, 4.5);
    expect(arr(r.column(0, s, e))).toEqual([3, 3.5, 4, 4.5]);
    expect(r.window(100, 200)).toEqual([8, 8]);
    expect(r.window(-5, 2.6)).toEqual([0, 1]);
  });

  it("toAligned over a window gives uPlot's [x, ...ys] of equal lengths", () => {
    const r = new RingBuffer(["time_s", "a", "b"], 6);
    for (let i = 0; i < 9; i++) r.push([i, i * 2, -i]);
    const data = r.toAligned(...r.window(5, 7));
    expect(data.map(arr)).toEqual([
      [5, 6, 7],
      [10, 12, 14],
      [-5, -6, -7],
    ]);
  });

  it("rejects a useless capacity", () => {
    expect(() => new RingBuffer(["t"], 1)).toThrow(RangeError);
  });
});
