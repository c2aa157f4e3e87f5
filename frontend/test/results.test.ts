import { describe, expect, it } from "vitest";
import {
  assessmentWindow,
  boundLines,
  boundText,
  type CampaignHistory,
  num,
  paddedWindow,
  pointsOf,
  rangeWith,
  resultClass,
  summaryText,
  trendOf,
  verdictCounts,
  verdictTally,
  verdictText,
  versionChanges,
  withUnit,
} from "../src/results/verdict";

describe("verdict and result words", () => {
  it("says the verdict, judging or not judged", () => {
    expect(verdictText("pass")).toBe("PASS");
    expect(verdictText("error")).toBe("ERROR");
    expect(verdictText(null, true)).toBe("judging…");
    expect(verdictText(undefined)).toBe("not judged");
  });
  it("colours a failed warning apart from a failure", () => {
    expect(resultClass("fail", "warning")).toBe("r-warn");
    expect(resultClass("fail", "error")).toBe("r-fail");
    expect(resultClass("error", "warning")).toBe("r-error");
    expect(resultClass(null)).toBe("r-none");
  });
  it("counts the assessments", () => {
    expect(summaryText({ total: 6, passed: 4, failed: 1, errors: 1, warnings: 1 })).toBe(
      "6 assessments: 4 passed, 1 failed, 1 error (1 warning)",
    );
    expect(summaryText({ total: 1, passed: 1, failed: 0, errors: 0, warnings: 0 })).toBe("1 assessment: 1 passed, 0 failed, 0 errors");
  });
});

describe("numbers and bounds", () => {
  it("formats to about four significant digits", () => {
    expect(num(612.345)).toBe("612.3");
    expect(num(0.2)).toBe("0.2");
    expect(num(-12)).toBe("-12");
    expect(num(1234567)).toBe("1.235e+6");
    expect(num(null)).toBe("–");
    expect(num(Number.NaN)).toBe("–");
    expect(withUnit(59.98765, "rad/s")).toBe("59.99 rad/s");
    expect(withUnit(null, "rad/s")).toBe("–");
  });
  it("says a bound", () => {
    expect(boundText(null, 700, "N m")).toBe("≤ 700 N m");
    expect(boundText(0.2, null, "")).toBe("≥ 0.2");
    expect(boundText(-0.5, 0.5, "rad/s")).toBe("-0.5 … 0.5 rad/s");
    expect(boundText(null, null, "x")).toBe("–");
  });
  it("draws an |x| bound on both signs", () => {
    const abs = boundLines({ bound: { max: 700 }, statistic: "max_abs" });
    expect(abs.map((l) => l.value)).toEqual([700, -700]);
    expect(abs.map((l) => l.label)).toEqual(["|x| max 700", "|x| max 700"]);
    expect(abs.map((l) => l.below)).toEqual([false, true]);
    const plain = boundLines({ bound: { min: 50, max: 70 }, statistic: "max" });
    expect(plain.map((l) => [l.value, l.label, l.below])).toEqual([
      [70, "max 70", false],
      [50, "min 50", true],
    ]);
  });
  it("takes the window from the assessment, else its step", () => {
    const a = { window_s: [1, 2], step: "s" } as never;
    expect(assessmentWindow(a, [])).toEqual([1, 2]);
    const b = { window_s: null, step: "swing" } as never;
    expect(assessmentWindow(b, [{ name: "swing", start_s: 0.5, end_s: 2 }])).toEqual([0.5, 2]);
    expect(assessmentWindow(b, [{ name: "swing", start_s: null, end_s: null }])).toBeNull();
    const [p0, p1] = paddedWindow([0.5, 2]);
    expect(p0).toBeCloseTo(0.2, 12);
    expect(p1).toBeCloseTo(2.3, 12);
    expect(paddedWindow([0, 10])).toEqual([0, 12]);
  });
  it("ranges over the data and the lines", () => {
    const [lo, hi] = rangeWith([1, 2, null, 3], [5]);
    expect(lo).toBeCloseTo(0.12, 12);
    expect(hi).toBeCloseTo(5.88, 12);
    expect(rangeWith([], [])).toEqual([0, 1]);
    expect(rangeWith([2, 2], [])[0]).toBeCloseTo(1.8, 12);
  });
});

describe("trend of an assessment over runs", () => {
  const history: CampaignHistory = {
    campaign_id: 3,
    runs: [
      {
        run_id: "r3",
        campaign_version: 2,
        created_at: "2026-12-18T03:00:00Z",
        mode: "simulation",
        status: "completed",
        verdict: "fail",
        assessments: [{ id: "A", title: "A new", result: "fail", measured: 80, bound_min: 50, bound_max: 70, unit: "rad/s" }],
      },
      {
        run_id: "r2",
        campaign_version: 1,
        created_at: "2026-12-18T02:00:00Z",
        mode: "hils",
        status: "stopped",
        verdict: "error",
        assessments: [{ id: "B", title: "B", result: "error", measured: null, bound_min: null, bound_max: 1, unit: "" }],
      },
      {
        run_id: "r1",
        campaign_version: 1,
        created_at: "2026-12-18T01:00:00Z",
        mode: "simulation",
        status: "completed",
        verdict: "pass",
        assessments: [{ id: "A", title: "A old", result: "pass", measured: 60, bound_min: 50, bound_max: 70, unit: "rad/s" }],
      },
    ],
    assessments: [{ id: "A", title: "A new", unit: "rad/s", bound_min: 50, bound_max: 70 }],
  };
  it("puts the oldest run first, with gaps where a run lacks it", () => {
    const t = trendOf(history, "A");
    expect(t.x).toEqual([1, 2, 3]);
    expect(t.runIds).toEqual(["r1", "r2", "r3"]);
    expect(t.measured).toEqual([60, null, 80]);
    expect(t.results).toEqual(["pass", "", "fail"]);
    expect([t.boundMin, t.boundMax, t.unit, t.title]).toEqual([50, 70, "rad/s", "A new"]);
    expect(pointsOf(t, "pass")).toEqual([60, null, null]);
    expect(t.versions).toEqual([1, 1, 2]);
    expect(versionChanges(t)).toEqual([{ x: 2.5, label: "v2" }]);
    expect(versionChanges({ x: [1, 2], versions: [null, null] })).toEqual([]);
    expect(pointsOf(t, "fail")).toEqual([null, null, 80]);
  });
  it("counts verdicts in a fixed order", () => {
    expect(verdictCounts({ none: 1, fail: 2, pass: 3 })).toEqual([
      ["pass", 3],
      ["fail", 2],
      ["none", 1],
    ]);
    expect(verdictTally(["pass", null, "pass", "fail"])).toBe("pass 2 · fail 1 · not judged 1");
  });
});
