import { describe, expect, it } from "vitest";
import { limitLinesFor } from "../src/plots/specs";
import { stepBands, stepProgress, stepTableOf } from "../src/plots/stepBands";

const table = [
  { index: 0, name: "dig", kind: "cycle", nominal_start_s: 0, nominal_s: 16 },
  { index: 1, name: "settle", kind: "wait", nominal_start_s: 16, nominal_s: 3 },
  { index: 2, name: "hold", kind: "hold", nominal_start_s: 19, nominal_s: 1 },
];

describe("step bands", () => {
  it("finds the runs of one step index; a band ends where the next begins", () => {
    const t = [0, 1, 2, 3, 4, 5, 6, 7];
    const k = [-1, 0, 0, 1, 1, 1, 2, -1];
    expect(stepBands(t, k, table)).toEqual([
      { index: 0, t0: 1, t1: 3, name: "dig" },
      { index: 1, t0: 3, t1: 6, name: "settle" },
      { index: 2, t0: 6, t1: 6, name: "hold" },
    ]);
  });

  it("skips gaps and no-step samples; unnamed steps get a number", () => {
    const t = [0, 1, null, 3, 4];
    const k = [null, 4, 4, Number.NaN, 4];
    expect(stepBands(t, k, [])).toEqual([
      { index: 4, t0: 1, t1: 1, name: "step 5" },
      { index: 4, t0: 4, t1: 4, name: "step 5" },
    ]);
    expect(stepBands([], [], table)).toEqual([]);
  });

  it("merges a min/max-decimated flicker at a boundary", () => {
    const t = [0, 1, 2, 2, 3, 4];
    const k = [0, 0, 1, 0, 0, 1];
    const b = stepBands(t, k, table);
    expect(b.map((x) => x.index)).toEqual([0, 1]);
    expect(b[0]).toMatchObject({ t0: 0, t1: 4 });
  });
});

describe("step table and progress", () => {
  it("reads the record's table, else derives it from the campaign document", () => {
    expect(stepTableOf({ steps: table })).toHaveLength(3);
    expect(stepTableOf({ sequence: { steps: table } })[1]!.name).toBe("settle");
    const doc = {
      campaign: { cycle: "digging-90deg" },
      steps: [
        { name: "dig", kind: "cycle", cycle: "digging-90deg", repetitions: 2 },
        { name: "w", kind: "wait", timeout_s: 3 },
        { name: "p", kind: "speed_profile", points: [[0, 0], [2.5, 10]] },
        { name: "s", kind: "set_parameter" },
      ],
    };
    expect(stepTableOf({ document: doc }, 16).map((s) => [s.name, s.nominal_start_s, s.nominal_s])).toEqual([
      ["dig", 0, 32],
      ["w", 32, 3],
      ["p", 35, 2.5],
      ["s", 37.5, 0],
    ]);
    expect(stepTableOf({ document: doc })[1]!.nominal_start_s).toBeNull(); // the cycle's length unknown
    expect(stepTableOf({ document: {} })).toEqual([]);
  });

  it("says which step plays, its time of the nominal, and the time left", () => {
    const p = stepProgress(table, 1, 1.25)!;
    expect(p.text).toBe("step 2 of 3: settle (wait) — 1.3 / 3.0 s, about 2.8 s left");
    expect(p.fraction).toBeCloseTo(1.25 / 3);
    expect(stepProgress(table, -1, 0)).toBeNull();
    expect(stepProgress([], 0, 2)!.text).toBe("step 1 of 1: step 1 — 2.0 s");
  });
});

describe("limit lines of recorded signals", () => {
  it("draws the levels of the limit each signal is held to", () => {
    const limits = { shaft_torque: { warn_Nm: 600, trip_Nm: 700 } };
    const v = (keys: string[]) => limitLinesFor(keys, limits).map((l) => l.value).sort((a, b) => a - b);
    expect(v(["torque_measured_Nm"])).toEqual([-700, -600, 600, 700]);
    expect(v(["torque_command_Nm", "torque_measured_Nm"])).toEqual([-740, -700, -620, -600, 600, 620, 700, 740]);
    expect(v(["motor_speed_rad_per_s"])).toEqual([-225, -215, 215, 225]);
    expect(v(["boom_stroke_m"])).toEqual([]);
  });
});
