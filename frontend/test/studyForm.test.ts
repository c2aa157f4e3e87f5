import { describe, expect, it } from "vitest";
import { placeFieldErrors } from "../src/api/errors";
import type { StudyParameterInfo } from "../src/api/types";
import { documentSummary, parametersOf, tableOf } from "../src/studies/studyDocument";
import {
  type StudyForm,
  fieldTitle,
  formOf,
  groupParameters,
  knownFields,
  newForm,
  newParamRow,
  pointCount,
  rowFields,
  studyField,
  studyFieldErrors,
} from "../src/studies/studyForm";
import { buildStudy } from "../src/studies/studyBuild";

const INFOS: StudyParameterInfo[] = [
  { key: "reducer.torsional_stiffness_N_m_per_rad", unit: "N_m_per_rad", description: "reducer stiffness", minimum: 1e4, maximum: 1e7, default: 2e5, positive: true, value: 2.5e5 },
  { key: "hydraulics.branches.p1_main_relief.relief.set_pressure_Pa", unit: "Pa", description: "relief set pressure", minimum: 1e6, maximum: 4e7, default: null, positive: true, value: 3e7 },
  { key: "solver.dt_s", unit: "s", description: "step", minimum: null, maximum: null, default: 0.001, positive: true, value: 0.001 },
  { key: "cycle.time_scale", unit: "", description: "cycle speed", minimum: 0.5, maximum: 2, default: 1, positive: false, value: 1 },
];

function form(patch: Partial<StudyForm>): StudyForm {
  return { ...newForm("short"), name: "s1", ...patch };
}

const row = (key: string, p: Partial<ReturnType<typeof newParamRow>> = {}) => ({ ...newParamRow(key), ...p });

describe("study point count (as the server counts)", () => {
  it("grid: the product of each parameter's levels or values", () => {
    const f = form({
      design: "grid",
      params: [row("a", { levels: "4" }), row("b", { useValues: true, values: "1, 2, 3" }), row("c", { levels: "2" })],
    });
    expect(pointCount(f)).toBe(24);
  });
  it("list: the values' length", () => {
    expect(pointCount(form({ design: "list", params: [row("a", { values: "1 2 3 4 5" }), row("b", { values: "1,2,3,4,5" })] }))).toBe(5);
  });
  it("saltelli N(D+2), morris r(D+1), the others samples", () => {
    const params = [row("a"), row("b"), row("c")];
    expect(pointCount(form({ design: "saltelli", samples: "64", params }))).toBe(64 * 5);
    expect(pointCount(form({ design: "morris", samples: "10", params }))).toBe(40);
    for (const design of ["random", "lhs", "sobol", "montecarlo"] as const) expect(pointCount(form({ design, samples: "32", params }))).toBe(32);
  });
  it("null while the inputs do not tell", () => {
    expect(pointCount(form({ design: "grid", params: [] }))).toBeNull();
    expect(pointCount(form({ design: "grid", params: [row("a", { levels: "x" })] }))).toBeNull();
    expect(pointCount(form({ design: "lhs", samples: "2.5", params: [row("a")] }))).toBeNull();
  });
});

describe("study fields per design", () => {
  it("shows the inputs each design needs", () => {
    expect(rowFields("grid", row("a"))).toEqual(["min", "max", "levels", "scale"]);
    expect(rowFields("grid", row("a", { useValues: true }))).toEqual(["values"]);
    expect(rowFields("list", row("a"))).toEqual(["values"]);
    expect(rowFields("lhs", row("a"))).toEqual(["min", "max", "scale"]);
    expect(rowFields("montecarlo", row("a", { distribution: "normal" }))).toEqual(["distribution", "mean", "std"]);
    expect(rowFields("montecarlo", row("a", { distribution: "lognormal" }))).toEqual(["distribution", "median", "sigma"]);
    expect(rowFields("montecarlo", row("a", { distribution: "triangular" }))).toEqual(["distribution", "min", "mode", "max"]);
  });
});

describe("building the study document", () => {
  const K = "reducer.torsional_stiffness_N_m_per_rad";
  it("sends what the design needs, numbers parsed", () => {
    const f = form({ design: "lhs", samples: "16", seed: "7", params: [row(K, { min: "1e5", max: "4e5", scale: "log" })], traceSignals: "a, b" });
    const b = buildStudy(f, INFOS);
    expect(b.errors).toEqual({});
    expect(tableOf(b.doc, "space")).toEqual({ design: "lhs", seed: 7, samples: 16 });
    expect(parametersOf(b.doc!)).toEqual([{ key: K, min: 1e5, max: 4e5, scale: "log" }]);
    expect(tableOf(b.doc, "outputs").trace_signals).toEqual(["a", "b"]);
    // and back to the same inputs
    const again = formOf(b.doc!);
    expect(again.params[0]!.min).toBe("100000");
    expect(again.samples).toBe("16");
  });
  it("grid sends no samples; min >= max and out of the declared range are reported but sent", () => {
    const f = form({ design: "grid", params: [row(K, { min: "5e6", max: "2e7", levels: "3" })] });
    const b = buildStudy(f, INFOS);
    expect(b.doc).not.toBeNull();
    expect(tableOf(b.doc, "space").samples).toBeUndefined();
    expect(b.errors["parameters[0].max"]).toMatch(/above the declared maximum/);
    const c = buildStudy(form({ design: "grid", params: [row(K, { min: "3e5", max: "2e5" })] }), INFOS);
    expect(c.errors["parameters[0].max"]).toBe("must be above min");
  });
  it("text that is not a number stops the save, at its field", () => {
    const b = buildStudy(form({ design: "random", samples: "many", params: [row(K, { min: "1 kN", max: "3e5" })] }), INFOS);
    expect(b.doc).toBeNull();
    expect(Object.keys(b.errors).sort()).toEqual(["parameters[0].min", "space.samples"]);
  });
  it("a key that is not the campaign's, a duplicate row, a log scale at 0", () => {
    const b = buildStudy(
      form({ design: "sobol", params: [row("nope.x", { min: "1", max: "2" }), row(K, { min: "2e5", max: "3e5" }), row(K, { min: "2e5", max: "3e5" })] }),
      INFOS,
    );
    expect(b.errors["parameters[0].key"]).toMatch(/not a parameter/);
    expect(b.errors["parameters[2].key"]).toMatch(/already varied/);
    const c = buildStudy(form({ design: "sobol", params: [row("cycle.time_scale", { min: "0", max: "1", scale: "log" })] }), INFOS);
    expect(c.errors["parameters[0].min"]).toMatch(/below the declared minimum|log scale/);
  });
  it("montecarlo distributions", () => {
    const b = buildStudy(form({ design: "montecarlo", params: [row("cycle.time_scale", { distribution: "normal", mean: "1", std: "0" })] }), INFOS);
    expect(b.errors["parameters[0].std"]).toBe("must be above 0");
    expect(parametersOf(b.doc!)[0]).toEqual({ key: "cycle.time_scale", distribution: "normal", mean: 1, std: 0 });
  });
});

describe("reading a stored document (the server's schema types it as a dict)", () => {
  it("takes what Study.to_dict() stores, its omitted keys as the server's defaults", () => {
    // to_dict() leaves out samples (grid), a linear scale and an empty values list
    const doc = {
      study: { name: "s", description: "", campaign: "c" },
      space: { design: "grid", seed: 0 },
      parameters: [{ key: "cycle.time_scale", min: 0.8, max: 1.2, levels: 3 }],
      outputs: { figures: ["duration_s"], assessments: false, trace_signals: [], trace_every_s: 0.1 },
      execution: { points_per_task: 4 },
    };
    const f = formOf(doc);
    expect([f.design, f.samples, f.seed, f.assessments, f.traceEvery, f.pointsPerTask]).toEqual(["grid", "", "0", false, "0.1", "4"]);
    expect(f.params[0]).toMatchObject({ key: "cycle.time_scale", useValues: false, min: "0.8", max: "1.2", levels: "3", scale: "linear" });
    expect(documentSummary(doc)).toEqual({ design: "grid", samples: undefined, keys: ["cycle.time_scale"] });
  });
  it("a missing or odd field reads as empty (the server names it on save)", () => {
    const f = formOf({ study: "x", space: { design: "nope", samples: "8" }, parameters: [null, { key: 3, values: [1, 2] }] });
    expect([f.name, f.campaign, f.design, f.samples]).toEqual(["", "", "grid", ""]);
    expect(f.params).toHaveLength(1);
    expect(f.params[0]).toMatchObject({ key: "", useValues: true, values: "1, 2" });
    expect(f.figures.length).toBeGreaterThan(0); // absent outputs: the server's default figures
    expect(documentSummary({})).toEqual({ design: "–", samples: undefined, keys: [] });
  });
});

describe("the server's 422s at the study form's fields", () => {
  it("maps loc after document onto the form's dotted names", () => {
    expect(studyField("document.parameters[1].min")).toBe("parameters[1].min");
    expect(studyField("document.parameters.1.min")).toBe("parameters[1].min");
    expect(studyField("document.space.samples")).toBe("space.samples");
    const body = {
      detail: [
        { loc: ["body", "document", "parameters[1]", "min"], msg: "below the declared minimum 10000" },
        { loc: ["body", "document", "space", "samples"], msg: "at least 2" },
        { loc: ["body", "document", "parameters", 0, "max", "extra"], msg: "deep" },
        { loc: ["body", "document", "parameters[1]"], msg: "unknown parameter" },
        { loc: ["body", "document", "parameters"], msg: "too many" },
        { loc: ["body", "document", "nonsense"], msg: "what" },
      ],
    };
    const errs = studyFieldErrors(body);
    expect(errs["parameters[1].min"]).toBe("below the declared minimum 10000");
    const f = form({ design: "grid", params: [row("a"), row("b")] });
    const placed = placeFieldErrors(errs, knownFields(f));
    expect(placed.fields["parameters[1].min"]).toBe("below the declared minimum 10000");
    expect(placed.fields["space.samples"]).toBe("at least 2");
    expect(placed.fields["parameters[0].max"]).toBe("extra: deep");
    expect(placed.fields["parameters[1].key"]).toBe("unknown parameter");
    expect(placed.fields.parameters).toBe("too many");
    expect(placed.general).toEqual(["nonsense: what"]);
  });
});

describe("the parameter picker", () => {
  it("groups by table and filters by the search", () => {
    const g = groupParameters(INFOS, "");
    expect(g.map(([t]) => t)).toEqual(["cycle", "hydraulics.branches.p1_main_relief.relief", "reducer", "solver"]);
    expect(groupParameters(INFOS, "relief").map(([t]) => t)).toEqual(["hydraulics.branches.p1_main_relief.relief"]);
    expect(groupParameters(INFOS, "STIFFNESS")[0]![1][0]!.key).toBe("reducer.torsional_stiffness_N_m_per_rad");
  });
});

describe("the error summary names fields as the form labels them", () => {
  it("a parameter's input by its key's last part, the rest by their labels", () => {
    const params = [newParamRow("reducer.torsional_stiffness_N_m_per_rad"), newParamRow()];
    expect(fieldTitle("parameters[0].min", { params })).toBe("torsional_stiffness_N_m_per_rad: min");
    expect(fieldTitle("parameters[1].key", { params })).toBe("parameter 2: parameter");
    expect(fieldTitle("space.samples", { params })).toBe("Samples");
    expect(fieldTitle("expected_version", { params })).toBe("expected_version");
  });
});
