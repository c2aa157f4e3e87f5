import { describe, expect, it } from "vitest";
import { calibrationDocumentOf, calibrationFieldNames, newCalibrationForm, parameterRowOf, placeCalibrationErrors, signalRowsOf } from "../src/fielddata/calibrationForm";
import { machineNameOf, newestFirst } from "../src/fielddata/calibrationView";
import { isNoReference, relativeFieldErrors } from "../src/fielddata/fieldApi";
import { differenceRows, formatDelay, measuredPlots, overlayPlots, previewPlots } from "../src/fielddata/measuredSeries";
import type { CalibrationSummary, ImportPreview, MeasuredComparison } from "../src/fielddata/types";
import { errorFrom } from "../src/api/errors";

/** A comparison as the contract describes it: boom stroke in m, swing angle in rad, 4 points. */
const CMP: MeasuredComparison = {
  run_id: "r42",
  cycle: "site-log-1",
  source_file: "site-log-1.csv",
  delay_s: 0.12,
  delay_signal: "boom_stroke_m",
  window_s: [0, 0.3],
  signals: [
    { signal: "boom_stroke_m", unit: "m", column: "s_boom", rms_difference: 0.004, max_abs_difference: 0.01, mean_difference: -0.001, reference_range: 0.8, rms_pct_of_range: 0.5, max_pct_of_range: 1.25 },
    { signal: "swing_angle_rad", unit: "rad", column: "phi", rms_difference: Math.PI / 180, max_abs_difference: Math.PI / 90, mean_difference: 0, reference_range: Math.PI / 2, rms_pct_of_range: null, max_pct_of_range: null },
  ],
  time_s: [0, 0.1, 0.2, 0.3],
  run: { boom_stroke_m: [0.1, 0.2, null, 0.4], swing_angle_rad: [0, Math.PI / 4, Math.PI / 2, Math.PI / 2] },
  measured: { boom_stroke_m: [0.11, 0.19, 0.3, Number.NaN] },
};

describe("a run against its measurement -> plot series and table", () => {
  it("one overlay per signal: time, run, measured, in display units (m -> mm, rad -> deg)", () => {
    const plots = measuredPlots(CMP);
    expect(plots.map((p) => p.spec.id)).toEqual(["measured-boom_stroke_m", "measured-swing_angle_rad"]);
    const boom = plots[0]!;
    expect(boom.spec.unit).toBe("mm");
    expect(boom.spec.series.map((s) => s.key)).toEqual(["run:boom_stroke_m", "measured:boom_stroke_m"]);
    expect(boom.spec.series[1]!.label).toContain("+120 ms");
    expect(boom.data[0]).toEqual([0, 0.1, 0.2, 0.3]);
    const run = boom.data[1]!;
    const meas = boom.data[2]!;
    expect(run[0]).toBeCloseTo(100, 9);
    expect(run[2]).toBeNull(); // a gap stays a gap
    expect(meas[1]).toBeCloseTo(190, 9);
    expect(meas[3]).toBeNull(); // NaN is no point
    const swing = plots[1]!;
    expect(swing.spec.unit).toBe("deg");
    expect(swing.data[1]![1]).toBeCloseTo(45, 9);
    expect(swing.data[2]).toEqual([null, null, null, null]); // no measured column: all gaps, same length
  });

  it("the differences in the display unit, the % of range as the server gave them", () => {
    const [boom, swing] = differenceRows(CMP.signals);
    expect(boom).toMatchObject({ signal: "boom_stroke_m", unit: "mm", rmsPct: 0.5, maxPct: 1.25 });
    expect(boom!.rms).toBeCloseTo(4, 9);
    expect(boom!.maxAbs).toBeCloseTo(10, 9);
    expect(boom!.range).toBeCloseTo(800, 9);
    expect(swing!.rms).toBeCloseTo(1, 9);
    expect(swing!.range).toBeCloseTo(90, 9);
    expect(swing!.rmsPct).toBeNull();
  });

  it("a difference the server could not compute (null) stays null, not 0", () => {
    const none = { signal: "arm_stroke_m", unit: "m", column: "s_arm", rms_difference: null, max_abs_difference: null, mean_difference: null, reference_range: null, rms_pct_of_range: null, max_pct_of_range: null };
    expect(differenceRows([none])[0]).toMatchObject({ unit: "mm", rms: null, maxAbs: null, mean: null, range: null });
  });

  it("formats the delay in ms with its sign", () => {
    expect(formatDelay(0.12)).toBe("+120 ms");
    expect(formatDelay(-0.0449)).toBe("-45 ms");
  });

  it("a 422 at run_id (no reference) is no error to show; another 422 is", () => {
    expect(isNoReference(errorFrom(422, { detail: [{ loc: ["path", "run_id"], field: "run_id", msg: "the run's cycle has no measured reference" }] }))).toBe(true);
    expect(isNoReference(errorFrom(422, { detail: [{ loc: ["query", "signals"], field: "signals", msg: "unknown signal" }] }))).toBe(false);
  });
});

describe("calibration overlay and preview -> plot series", () => {
  it("measured, before, after per signal", () => {
    const plots = overlayPlots({
      time_s: [0, 1],
      units: { boom_stroke_m: "m" },
      measured: { boom_stroke_m: [0.5, 0.6] },
      before: { boom_stroke_m: [0.4, 0.5] },
      after: { boom_stroke_m: [0.49, null] },
    });
    expect(plots).toHaveLength(1);
    expect(plots[0]!.spec.series.map((s) => s.label)).toEqual(["measured", "model before", "model after"]);
    expect(plots[0]!.data[3]![0]).toBeCloseTo(490, 9);
    expect(plots[0]!.data[3]![1]).toBeNull();
  });

  it("the preview: pilots together in MPa, the speed target apart, the reference by unit", () => {
    const p: ImportPreview = {
      duration_s: 0.02,
      sample_period_s: 0.01,
      rows: 3,
      cycle: {
        time_s: [0, 0.01, 0.02],
        columns: { boom_pilot_Pa: [0, 1e6, 2e6], arm_pilot_Pa: [0, 0, 0], bucket_pilot_Pa: [0, 0, 0], motor_speed_target_rad_per_s: [0, 10, 20] },
      },
      reference: { time_s: [0, 0.01, 0.02], columns: { boom_stroke_m: [1, 1.1, null], arm_stroke_m: [0.5, 0.5, 0.5] }, units: { boom_stroke_m: "m", arm_stroke_m: "m" } },
      bridged_gaps: [],
      warnings: [],
    };
    const plots = previewPlots(p);
    expect(plots.map((x) => x.spec.unit)).toEqual(["MPa", "rad/s", "mm"]);
    expect(plots[0]!.spec.series).toHaveLength(3);
    expect(plots[0]!.data[1]).toEqual([0, 1, 2]);
    expect(plots[2]!.spec.series.map((s) => s.key)).toEqual(["boom_stroke_m", "arm_stroke_m"]);
    expect(plots[2]!.data[1]![2]).toBeNull();
  });
});

describe("the calibration form", () => {
  const infos = [
    { key: "swing.motor_friction_Nm", unit: "N_m", description: "Coulomb friction", min: 0, max: 50, value: 12 },
    { key: "hydraulics.boom.leak_m3_per_s_Pa", unit: "m3_per_s_Pa", description: "leakage", min: null, max: null, value: 1e-12 },
  ];

  it("sends the declared parameters, the used signals with their weights, the window, the delay", () => {
    const form = {
      ...newCalibrationForm("excavator-20t", "site-log-1"),
      name: "cal-1",
      window_start_s: "5",
      window_end_s: "55",
      method: "least_squares" as const,
      max_evaluations: "200",
      parameters: infos.map(parameterRowOf),
      signals: signalRowsOf(["boom_stroke_m", "arm_stroke_m", "swing_angle_rad"]),
    };
    form.signals[1] = { ...form.signals[1]!, use: false };
    form.signals[2] = { ...form.signals[2]!, weight: "2" };
    const { document, errors } = calibrationDocumentOf(form);
    expect(errors).toEqual({});
    expect(document).toEqual({
      calibration: { name: "cal-1", machine: "excavator-20t", cycle: "site-log-1", window_s: [5, 55], method: "least_squares", max_evaluations: 200, delay: "estimate" },
      parameters: [
        { key: "swing.motor_friction_Nm", min: 0, max: 50, initial: 12 },
        { key: "hydraulics.boom.leak_m3_per_s_Pa", initial: 1e-12 },
      ],
      signals: [{ name: "boom_stroke_m" }, { name: "swing_angle_rad", weight: 2 }],
    });
    // the second *sent* signal is the third row: its errors are named signals[1]
    expect(calibrationFieldNames(form)).toContain("signals[1].weight");
    expect(calibrationFieldNames(form)).not.toContain("signals[2].weight");
  });

  it("puts the server's errors at parameter rows, the pair and the 409 at the form's first input", () => {
    const form = { ...newCalibrationForm("m", "c"), parameters: infos.map(parameterRowOf), signals: signalRowsOf(["a", "b"]) };
    const known = calibrationFieldNames(form);
    const err = errorFrom(422, {
      detail: [
        { loc: ["body", "document", "parameters", 0, "min"], field: "parameters[0].min", msg: "below the declared minimum 0", type: "value_error" },
        { loc: ["body", "document", "calibration", "window_s"], msg: "the window ends after the cycle (60 s)", type: "value_error" },
        { loc: ["body", "document", "signals", 1, "name"], field: "signals[1].name", msg: "b is no reference signal", type: "value_error" },
      ],
    });
    const placed = placeCalibrationErrors(relativeFieldErrors(err.fieldErrors, "document"), known);
    expect(placed.fields["parameters[0].min"]).toBe("below the declared minimum 0");
    expect(placed.fields["calibration.window_s[0]"]).toContain("60 s");
    expect(placed.fields["signals[1].name"]).toContain("no reference");
    expect(placed.general).toEqual([]);
    const busy = errorFrom(409, { detail: [{ loc: ["body", "calibration"], field: "calibration", msg: "a HILS run is active", type: "conflict" }] });
    expect(placeCalibrationErrors(busy.fieldErrors, known).fields["calibration.name"]).toBe("a HILS run is active");
  });

  it("a fixed delay needs its value; numbers are checked at their field", () => {
    const form = { ...newCalibrationForm("m", "c"), delay: "fixed" as const, max_evaluations: "12.5", window_start_s: "3" };
    const { errors } = calibrationDocumentOf(form);
    expect(Object.keys(errors).sort()).toEqual(["calibration.delay", "calibration.max_evaluations", "calibration.window_s[1]"]);
    const ok = calibrationDocumentOf({ ...form, delay_s: "-0.05", max_evaluations: "12", window_end_s: "9" });
    expect(ok.errors).toEqual({});
    expect(ok.document.calibration.delay).toBe(-0.05);
  });

  it("lists calibrations newest first; the written machine's name", () => {
    const row = (id: number, created_at: string): CalibrationSummary => ({ id, name: `c${id}`, machine: "m", cycle: "c", status: "done", created_by: "e", created_at, ended_at: null });
    expect(newestFirst([row(1, "2026-12-01T10:00:00Z"), row(3, "2026-12-02T09:00:00Z"), row(2, "2026-12-01T11:00:00Z")]).map((r) => r.id)).toEqual([3, 2, 1]);
    expect(machineNameOf("models/machines/excavator-20t-cal-3.toml")).toBe("excavator-20t-cal-3");
    expect(machineNameOf("excavator-20t-cal-3")).toBe("excavator-20t-cal-3");
  });
});
