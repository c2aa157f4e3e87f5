import { describe, expect, it, vi } from "vitest";
import { ApiClient } from "../src/api/client";
import { ApiError } from "../src/api/errors";
import { StudiesApi } from "../src/api/studies";
import type { LiveStudy, ResultColumn } from "../src/api/types";
import { LiveStore } from "../src/live/store";
import { brushOf, brushText, brushedIndices, inBrushes, parallelLayout, rampColor, scaleTo, withBrush } from "../src/studies/parallelCoordinates";
import {
  axisLabels,
  columnHeader,
  exponentColumn,
  formatCell,
  inputNumber,
  paddedRange,
  plotColumns,
  scatterData,
  shortLabel,
  wrapLabel,
} from "../src/studies/resultColumns";
import { sensitivityChart, sensitivityNote, sensitivityOutputs } from "../src/studies/sensitivityData";
import { durationText, progressDetail, progressOf, pointsText } from "../src/studies/studyProgress";

const COLUMNS: ResultColumn[] = [
  { name: "index", kind: "index", unit: null },
  { name: "status", kind: "status", unit: null },
  { name: "wall_s", kind: "result", unit: "s" },
  { name: "p:reducer.torsional_stiffness_N_m_per_rad", kind: "parameter", unit: "N_m_per_rad" },
  { name: "p:cycle.time_scale", kind: "parameter", unit: "" },
  { name: "f:shaft_torque_peak_Nm", kind: "figure", unit: "N m" },
  { name: "a:peak_torque", kind: "assessment", unit: null },
  { name: "r:peak_torque", kind: "result", unit: null },
];

const ROWS = [
  { index: 0, status: "ok", "p:reducer.torsional_stiffness_N_m_per_rad": 1e5, "p:cycle.time_scale": 1, "f:shaft_torque_peak_Nm": 400 },
  { index: 1, status: "ok", "p:reducer.torsional_stiffness_N_m_per_rad": 3e5, "p:cycle.time_scale": 1, "f:shaft_torque_peak_Nm": 600 },
  { index: 2, status: "failed", "p:reducer.torsional_stiffness_N_m_per_rad": 2e5, "p:cycle.time_scale": 1, "f:shaft_torque_peak_Nm": null },
];

describe("results columns", () => {
  it("headers name the column without its prefix, with its unit", () => {
    expect(columnHeader(COLUMNS[3]!)).toBe("reducer.torsional_stiffness_N_m_per_rad [N m/rad]");
    expect(columnHeader(COLUMNS[4]!)).toBe("cycle.time_scale");
    expect(columnHeader(COLUMNS[2]!)).toBe("wall_s [s]");
    expect(columnHeader(COLUMNS[0]!)).toBe("index");
  });
  it("cells at a readable precision", () => {
    expect(formatCell(null)).toBe("–");
    expect(formatCell(42)).toBe("42");
    expect(formatCell(0.123456)).toBe("0.1235");
    expect(formatCell(123456.789)).toBe("123500");
    expect(formatCell(2.5e7 + 0.5)).toBe("2.5e7");
    expect(formatCell(5e7)).toBe("5e7");
    expect(formatCell(123456789)).toBe("1.235e8");
    expect(formatCell(2e-5)).toBe("2e-5");
    expect(formatCell(0.714)).toBe("0.714");
    expect(formatCell(0.71428571)).toBe("0.7143");
    expect(formatCell(-0.0004)).toBe("-4e-4");
    expect(formatCell("pass")).toBe("pass");
    expect(formatCell(true)).toBe("yes");
  });
  it("a column's numbers read alike; inputs keep full precision", () => {
    expect(exponentColumn([2.5e7, 5e5, null, "x"])).toBe(true);
    expect(exponentColumn([0.714, 0.5, 0])).toBe(false);
    expect(exponentColumn([2e-5, 4e-4, 0])).toBe(true);
    expect(formatCell(5e5, true)).toBe("5e5");
    expect(formatCell(0, true)).toBe("0");
    expect(inputNumber(25000000)).toBe("2.5e7");
    expect(inputNumber(123456789.5)).toBe("1.234567895e8");
    expect(inputNumber(1440)).toBe("1440");
    expect(inputNumber(0.05)).toBe("0.05");
  });
  it("plot axes: exponent ticks when large, short wrapped names", () => {
    expect(axisLabels([3e7, 4e7, 5e7])).toEqual(["3e7", "4e7", "5e7"]);
    expect(axisLabels([0, 0.5, 1])).toEqual(["0.0", "0.5", "1.0"]);
    expect(shortLabel("p:reducer.torsional_stiffness_N_m_per_rad")).toBe("torsional_stiffness_N_m_per_rad");
    expect(wrapLabel("torsional_stiffness_N_m_per_rad", 22, 2)).toEqual(["torsional_stiffness_N_", "m_per_rad"]);
    expect(wrapLabel("a_very_long_name_that_goes_on_and_on_and_on", 12, 2)).toEqual(["a_very_long_", "name_that_…"]);
    expect(wrapLabel("wall_s", 22, 2)).toEqual(["wall_s"]);
  });
  it("the server's unit tokens read as units", () => {
    expect(columnHeader({ name: "p:reducer.torsional_stiffness_N_m_per_rad", kind: "parameter", unit: "N_m_per_rad" })).toBe(
      "reducer.torsional_stiffness_N_m_per_rad [N m/rad]",
    );
    expect(columnHeader({ name: "f:swing_energy_recovered_fraction", kind: "figure", unit: "1" })).toBe("swing_energy_recovered_fraction");
    expect(columnHeader({ name: "a:peak_torque", kind: "assessment", unit: null })).toBe("peak_torque");
  });
  it("plots use parameters as inputs and figures, assessments, wall time as outputs", () => {
    const { inputs, outputs } = plotColumns(COLUMNS);
    expect(inputs.map((c) => c.name)).toEqual(["p:reducer.torsional_stiffness_N_m_per_rad", "p:cycle.time_scale"]);
    expect(outputs.map((c) => c.name)).toEqual(["f:shaft_torque_peak_Nm", "a:peak_torque", "wall_s"]);
  });
  it("scatter leaves out points without both values", () => {
    const s = scatterData(ROWS, "p:reducer.torsional_stiffness_N_m_per_rad", "f:shaft_torque_peak_Nm");
    expect(s.points.map((p) => p.index)).toEqual([0, 1]);
    expect(s.xRange[0]).toBeLessThan(1e5);
    expect(s.xRange[1]).toBeGreaterThan(3e5);
    expect(paddedRange([5])).toEqual([4.5, 5.5]);
    expect(paddedRange([])).toEqual([0, 1]);
  });
});

describe("parallel coordinates", () => {
  it("scales each axis to its data and colours by an output", () => {
    const axes = COLUMNS.filter((c) => c.kind === "parameter" || c.kind === "figure");
    const { axes: a, lines } = parallelLayout(ROWS, axes, "f:shaft_torque_peak_Nm");
    expect(a.map((x) => [x.min, x.max])).toEqual([
      [1e5, 3e5],
      [1, 1],
      [400, 600],
    ]);
    expect(lines[0]!.ys).toEqual([0, 0.5, 0]); // a constant axis puts its value in the middle
    expect(lines[1]!.ys).toEqual([1, 0.5, 1]);
    expect(lines[2]!.ys).toEqual([0.5, 0.5, null]); // the failed point has no output
    expect(lines.map((l) => l.colorT)).toEqual([0, 1, null]);
    expect(scaleTo(5, 0, 10)).toBe(0.5);
    expect(scaleTo(20, 0, 10)).toBe(1);
    expect(rampColor(0)).toBe("rgb(0, 114, 178)");
    expect(rampColor(null)).toBe("#8c939d");
  });
});

describe("brushing the parallel plot", () => {
  const K = "p:reducer.torsional_stiffness_N_m_per_rad";
  const F = "f:shaft_torque_peak_Nm";
  it("a drag covers the range between its ends, either direction, clamped to the axis", () => {
    const axis = { min: 1e5, max: 3e5 };
    expect(brushOf(axis, 0.25, 0.75)).toEqual([1.5e5, 2.5e5]);
    expect(brushOf(axis, 0.75, 0.25)).toEqual([1.5e5, 2.5e5]);
    expect(brushOf(axis, -0.2, 1.4)).toEqual([1e5, 3e5]); // past the ends: the axis' own ends, exactly
    expect(brushOf({ min: 1, max: 1 }, 0.1, 0.2)).toEqual([1, 1]); // one value: the brush keeps it
  });
  it("a point is highlighted when it is inside every brush; one without a value is not", () => {
    expect(brushedIndices(ROWS, {})).toBeNull(); // nothing brushed: every point counts
    let b = withBrush({}, K, [1.5e5, 3e5]);
    expect([...brushedIndices(ROWS, b)!]).toEqual([1, 2]);
    b = withBrush(b, F, [500, 700]);
    expect([...brushedIndices(ROWS, b)!]).toEqual([1]); // point 2 failed: no torque, outside
    expect(inBrushes(ROWS[2]!, { [F]: [0, 1e9] })).toBe(false);
    expect(inBrushes(ROWS[0]!, { [K]: [1e5, 1e5] })).toBe(true); // the ends are inside
    b = withBrush(b, K, null); // a click on the axis removes its brush
    expect(Object.keys(b)).toEqual([F]);
    expect([...brushedIndices(ROWS, b)!]).toEqual([1]);
  });
  it("the table says the filter in the columns' order, with units", () => {
    const b = { [F]: [500, 700] as [number, number], [K]: [1.5e5, 3e6] as [number, number] };
    expect(brushText(b, COLUMNS)).toEqual(["torsional_stiffness_N_m_per_rad 150000 … 3e6 N m/rad", "shaft_torque_peak_Nm 500 … 700 N m"]);
  });
});

describe("sensitivity bars", () => {
  it("sobol: S1 and ST with whiskers, the largest total effect first", () => {
    const c = sensitivityChart("sobol", [
      { parameter: "a", S1: 0.1, S1_conf: 0.05, ST: 0.2, ST_conf: 0.1 },
      { parameter: "b", S1: 0.6, S1_conf: 0.1, ST: 0.7, ST_conf: 0.2 },
      { parameter: "c", S1: -0.02, S1_conf: 0.03, ST: 0.01, ST_conf: null },
    ]);
    expect(c.series).toEqual(["S1", "ST"]);
    expect(c.groups.map((g) => g.parameter)).toEqual(["b", "a", "c"]);
    const st = c.groups[0]!.bars[1]!;
    expect([st.label, st.value]).toEqual(["ST", 0.7]);
    expect(st.lo).toBeCloseTo(0.5);
    expect(st.hi).toBeCloseTo(0.9);
    expect(c.groups[2]!.bars[1]!.lo).toBeNull();
    expect(c.max).toBeCloseTo(0.9);
    expect(c.min).toBeCloseTo(-0.05);
  });
  it("morris: mu* (with its confidence) and sigma", () => {
    const c = sensitivityChart("morris", [
      { parameter: "a", mu_star: 3, mu_star_conf: 1, sigma: 2 },
      { parameter: "b", mu_star: 10, sigma: 4 },
    ]);
    expect(c.series).toEqual(["mu*", "sigma"]);
    expect(c.groups.map((g) => g.parameter)).toEqual(["b", "a"]);
    expect(c.groups[1]!.bars).toEqual([
      { label: "mu*", value: 3, lo: 2, hi: 4 },
      { label: "sigma", value: 2, lo: null, hi: null },
    ]);
    expect(c.max).toBe(10);
    expect(c.min).toBe(0);
  });
  it("rbd_fast (lhs, random, sobol, montecarlo designs): S1 with its confidence, ranked by S1", () => {
    // hils.studies.sensitivity: {"parameter", "S1", "S1_conf"}
    const c = sensitivityChart("rbd_fast", [
      { parameter: "a", S1: 0.05, S1_conf: 0.01 },
      { parameter: "b", S1: 0.3, S1_conf: null },
      { parameter: "c", S1: -0.04, S1_conf: 0.2 },
    ]);
    expect(c.series).toEqual(["S1"]);
    expect(c.groups.map((g) => g.parameter)).toEqual(["b", "a", "c"]);
    expect(c.groups[0]!.bars[0]!.lo).toBeNull();
    expect(c.min).toBeCloseTo(-0.24);
  });

  it("an index the server gives as null (not finite) is left out", () => {
    const c = sensitivityChart("sobol", [{ parameter: "a", S1: null, S1_conf: null, ST: 0.3, ST_conf: 0.1 }]);
    expect(c.groups[0]!.bars.map((b) => b.label)).toEqual(["ST"]);
  });
  it("the note: its head, and the outputs without indices grouped by why", () => {
    const n = sensitivityNote(
      "first-order S1 by RBD-FAST (any sample); no indices for f:a_J: 6 finite points: RBD-FAST needs at least 20; a:REQ-1: the output does not vary; f:b_Nm: 6 finite points: RBD-FAST needs at least 20",
    );
    expect(n.head).toBe("first-order S1 by RBD-FAST (any sample)");
    expect(n.missing).toEqual([
      { reason: "6 finite points: RBD-FAST needs at least 20", outputs: ["f:a_J", "f:b_Nm"] },
      { reason: "the output does not vary", outputs: ["a:REQ-1"] },
    ]);
    expect(sensitivityNote("a grid design gives no sensitivity indices").missing).toEqual([]);
  });
  it("no indices: no outputs (the page shows the note)", () => {
    expect(sensitivityOutputs({ method: "none", note: "a grid gives no indices", outputs: {} })).toEqual([]);
    expect(sensitivityOutputs({ method: "sobol", note: "", outputs: { "f:x": [{ parameter: "a", S1: 1 }], "f:y": [] } })).toEqual(["f:x"]);
  });
});

describe("study progress", () => {
  const study = { state: "running" as const, points: 32, progress: { total: 32, done: 12, failed: 1, resumed: 0, elapsed_s: 60, rate_per_min: 12, eta_s: 100, workers: 4 } };
  it("the live entry wins over the polled study", () => {
    expect(pointsText(progressOf(study, null))).toBe("12 / 32 points");
    const live: LiveStudy = { id: 1, name: "s", state: "running", total: 32, done: 20, failed: 0, rate_per_min: 10, eta_s: 72, workers: 3 };
    expect(progressDetail(progressOf(study, live))).toBe("20 / 32 points · 10.0 points/min · 1 min 12 s left · 3 workers");
    expect(progressDetail(progressOf(study, null))).toBe("12 / 32 points · 12.0 points/min · 1 min 40 s left · 1 failed · 4 workers");
    expect(pointsText(progressOf({ state: "idle", points: 9, progress: null }, null))).toBe("0 / 9 points");
    expect(durationText(3725)).toBe("1 h 02 min");
    expect(durationText(null)).toBe("–");
  });
  it("the live store keeps the state message's studies (absent: unchanged; an older server: null)", () => {
    const s = new LiveStore(null, () => {}, ["time_s"]);
    const state = (extra: object) => ({ type: "state" as const, server_time_s: 1, run_id: null, state: {}, health: {}, alarms: [], latch: null, alarm_latch: { active: 0, latest: [] }, ...extra });
    s.handle(state({}));
    expect(s.studies).toBeNull();
    expect(s.study(1)).toBeNull();
    s.handle(state({ studies: [{ id: 1, name: "s", state: "running", total: 4, done: 1, failed: 0, rate_per_min: 6, eta_s: 30, workers: 2 }] }));
    expect(s.study(1)?.done).toBe(1);
    s.handle(state({}));
    expect(s.study(1)?.done).toBe(1);
    s.handle(state({ studies: [] }));
    expect(s.study(1)).toBeNull();
  });
});

describe("the studies client", () => {
  it("calls the contract's paths with the cookie, and raises the server's errors", async () => {
    const calls: Array<[string, RequestInit | undefined]> = [];
    const fetchFn = vi.fn(async (url: string, init?: RequestInit) => {
      calls.push([url, init]);
      if (url.endsWith("/run")) return new Response(JSON.stringify({ detail: "a HILS run is active on the bench" }), { status: 409, headers: { "content-type": "application/json" } });
      return new Response(JSON.stringify({ columns: [], rows: [], total: 0 }), { status: 200, headers: { "content-type": "application/json" } });
    });
    const api = new StudiesApi(new ApiClient({}, fetchFn as unknown as typeof fetch));
    await api.results(3, { sort: "f:x", order: "desc", limit: 25, offset: 50 });
    expect(calls[0]![0]).toBe("/api/studies/3/results?sort=f%3Ax&order=desc&limit=25&offset=50");
    expect(calls[0]![1]!.credentials).toBe("same-origin");
    await api.parameters("short run");
    expect(calls[1]![0]).toBe("/api/study-parameters?campaign=short+run");
    const err = await api.run(3, true).catch((e: unknown) => e);
    expect(err).toBeInstanceOf(ApiError);
    expect((err as ApiError).kind).toBe("conflict");
    expect((err as ApiError).message).toBe("a HILS run is active on the bench");
    expect(JSON.parse(String(calls[2]![1]!.body))).toEqual({ fresh: true });
    expect(api.links(3).csv).toBe("/api/studies/3/results.csv");
  });
});
