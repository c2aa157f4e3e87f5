import { describe, expect, it } from "vitest";
import { arraySource, minMaxDecimate } from "../src/live/decimate";

function series(n: number, f: (i: number) => number) {
  const t = Array.from({ length: n }, (_, i) => i * 0.001);
  return { t, y: t.map((_, i) => f(i)) };
}

describe("minMaxDecimate", () => {
  it("keeps every sample of a small window", () => {
    const { t, y } = series(10, (i) => i);
    const d = minMaxDecimate(arraySource(t, [y]), 1, 20);
    expect(d.data[0]).toEqual(t);
    expect(d.data[1]).toEqual(y);
    expect(d.gaps).toEqual([]);
  });

  it("reduces to two points per bucket and keeps a one-sample peak", () => {
    const { t, y } = series(10_000, (i) => (i === 4321 ? 99 : Math.sin(i / 500)));
    const d = minMaxDecimate(arraySource(t, [y]), 1, 100);
    expect(d.points).toBeLessThanOrEqual(200);
    expect(Math.max(...(d.data[1] as number[]))).toBe(99);
    expect(Math.min(...(d.data[1] as number[]))).toBeCloseTo(-1, 3);
    // time stays increasing
    const tt = d.data[0] as number[];
    for (let i = 1; i < tt.length; i++) expect(tt[i]!).toBeGreaterThanOrEqual(tt[i - 1]!);
  });

  it("orders a bucket's min and max as they occurred", () => {
    const t = [0, 1, 2, 3, 4, 5, 6, 7];
    const falling = [5, 9, 1, 0, 3, 2, 8, 4]; // bucket 1: max 9 before min 0; bucket 2: min 2 before max 8
    const d = minMaxDecimate(arraySource(t, [falling]), 1, 2);
    expect(d.data[0]).toEqual([0, 3, 4, 7]);
    expect(d.data[1]).toEqual([9, 0, 2, 8]);
  });

  it("decimates several signals on one time axis", () => {
    const { t, y } = series(1000, (i) => i);
    const neg = y.map((v) => -v);
    const d = minMaxDecimate(arraySource(t, [y, neg]), 2, 10);
    expect(d.data).toHaveLength(3);
    expect(d.data[1]!.length).toBe(d.data[0]!.length);
    expect(d.data[2]!.length).toBe(d.data[0]!.length);
    expect(d.data[1]![0]).toBe(0);
    expect(d.data[2]![0]).toBe(-0);
  });

  it("breaks the line at a time gap and reports it", () => {
    const t = [0, 0.01, 0.02, 1.0, 1.01, 1.02];
    const y = [1, 2, 3, 4, 5, 6];
    const d = minMaxDecimate(arraySource(t, [y]), 1, 100, 0.1);
    expect(d.gaps).toEqual([[0.02, 1.0]]);
    expect(d.data[1]).toContain(null);
    const big = series(5000, () => 1);
    big.t.splice(2500); // samples 0..2499, then a hole, then more
    const later = Array.from({ length: 2500 }, (_, i) => 10 + i * 0.001);
    const tt = [...big.t, ...later];
    const yy = tt.map(() => 1);
    const d2 = minMaxDecimate(arraySource(tt, [yy]), 1, 50, 0.1);
    expect(d2.gaps).toHaveLength(1);
    expect(d2.gaps[0]![0]).toBeCloseTo(2.499, 6);
    expect(d2.gaps[0]![1]).toBe(10);
  });

  it("turns NaN into null and a window of NaN into nulls", () => {
    const t = [0, 1, 2, 3];
    const d = minMaxDecimate(arraySource(t, [[NaN, 1, NaN, 2]]), 1, 10);
    expect(d.data[1]).toEqual([null, 1, null, 2]);
    const t2 = Array.from({ length: 100 }, (_, i) => i);
    const d2 = minMaxDecimate(arraySource(t2, [t2.map(() => NaN)]), 1, 5);
    expect((d2.data[1] as (number | null)[]).every((v) => v === null)).toBe(true);
  });

  it("works on a sub-range", () => {
    const { t, y } = series(100, (i) => i);
    const d = minMaxDecimate(arraySource(t, [y]), 1, 100, Infinity, 10, 20);
    expect(d.data[1]).toEqual(y.slice(10, 20));
  });
});
