import { describe, expect, it } from "vitest";
import { placeFieldErrors } from "../src/api/errors";
import {
  assessmentGroups,
  buildSequence,
  move,
  newAssessment,
  newStep,
  removeStep,
  renameStep,
  resolveLimit,
  sequenceFieldNames,
  sequenceOf,
} from "../src/forms/sequenceForm";
import demoJson from "./fixtures/demo-test.json";

// models/campaigns/demo-test.toml as JSON, and as the server stores it (test/fixtures/demo-test.json)
const demo = demoJson as unknown as { toml: Record<string, unknown>; stored: Record<string, unknown> };
const pick = (d: Record<string, unknown>) => ({ sequence: d.sequence, steps: d.steps, assessments: d.assessments });

describe("sequence editor: document <-> form model", () => {
  it("round-trips demo-test.toml's steps, settable keys and assessments", () => {
    const built = buildSequence(sequenceOf(demo.toml));
    expect(built.errors).toEqual({});
    expect(built.parts).toEqual(pick(demo.toml));
  });

  it("round-trips the document the server stores (its defaults written out)", () => {
    const built = buildSequence(sequenceOf(demo.stored));
    expect(built.errors).toEqual({});
    expect(built.parts).toEqual(pick(demo.stored));
  });

  it("leaves empty parts out: a campaign without steps sends neither", () => {
    const m = sequenceOf({ campaign: { name: "x" } });
    expect(m.steps).toEqual([]);
    expect(buildSequence(m).parts).toEqual({});
    expect(buildSequence({ settable: ["", " "], steps: [], assessments: [] }).parts).toEqual({});
  });

  it("reorders and removes steps; the assessments follow a renamed step", () => {
    let m = sequenceOf(demo.toml);
    const names = () => m.steps.map((s) => s.name);
    expect(names()).toEqual(["dig", "settle", "load the bucket", "loaded swing", "feedback loss"]);
    m = { ...m, steps: move(m.steps, 1, 1) };
    expect(names()).toEqual(["dig", "load the bucket", "settle", "loaded swing", "feedback loss"]);
    expect(move(m.steps, 0, -1).map((s) => s.name)).toEqual(names()); // at the top: unchanged
    const steps = buildSequence(m).parts.steps!;
    expect(steps.map((s) => s.name)).toEqual(names());
    expect(steps[2]).toEqual((demo.toml.steps as unknown[])[1]); // the wait step, moved whole
    m = renameStep(m, 2, "settled");
    expect(m.assessments.filter((a) => a.step === "settled").map((a) => a.fields.id)).toEqual(["REQ-SW-01"]);
    const kept = removeStep(m, 0, false);
    expect(kept.steps).toHaveLength(4);
    expect(kept.assessments).toHaveLength(8); // still naming "dig": the server says it is unknown
    const dropped = removeStep(m, 0, true);
    expect(dropped.assessments.map((a) => a.step)).not.toContain("dig");
    expect(dropped.assessments).toHaveLength(4);
  });

  it("groups the assessments under their step in step order, then the whole run", () => {
    const m = sequenceOf(demo.toml);
    m.assessments.push(newAssessment("event", "", m.assessments));
    m.assessments.push({ ...newAssessment("statistic", "gone", m.assessments) });
    const g = assessmentGroups(m);
    expect(g.map((x) => [x.step, x.items.length, x.known])).toEqual([
      ["dig", 4, true],
      ["settle", 1, true],
      ["load the bucket", 0, true],
      ["loaded swing", 2, true],
      ["feedback loss", 1, true],
      ["", 1, true],
      ["gone", 1, false],
    ]);
    expect(g[0]!.items.map((x) => x.index)).toEqual([0, 1, 2, 3]);
  });

  it("parses numbers, names a text that is not one by the server's field", () => {
    const m = sequenceOf({});
    m.steps.push(newStep("hold", m.steps), newStep("speed_profile", m.steps), newStep("fault", m.steps));
    m.steps[0]!.fields.duration_s = "2 s";
    m.steps[1]!.points[1] = ["1", "fast"];
    m.steps[2]!.fields.value = "5"; // a feedback_loss takes no value: not sent
    m.assessments.push(newAssessment("statistic", m.steps[0]!.name, []));
    m.assessments[0]!.fields.limit = "shaft_torque.trip";
    m.assessments[0]!.fields.max = "100"; // the limit is the bound: min/max not sent
    const b = buildSequence(m);
    expect(b.errors).toEqual({ "steps[0].duration_s": expect.any(String), "steps[1].points[1][1]": expect.any(String) });
    expect(b.parts.steps![2]).toEqual({ name: m.steps[2]!.name, kind: "fault", fault: "feedback_loss", duration_s: 0.5 });
    expect(b.parts.assessments![0]).toMatchObject({ limit: "shaft_torque.trip", step: m.steps[0]!.name });
    expect(b.parts.assessments![0]).not.toHaveProperty("max");
  });

  it("places the server's 422 fields at the step's and the assessment's inputs", () => {
    const m = sequenceOf(demo.toml);
    const known = sequenceFieldNames(m);
    const placed = placeFieldErrors(
      {
        "steps[1].timeout_s": "must be > 0 and at most 3600 s (got 0)",
        "steps[3].points[1][0]": "times must increase",
        "steps[0].duration_s": "does not apply to kind cycle",
        "assessments[0].max": "a bound is required",
        "assessments[7].within_s": "must be > 0 s",
        "sequence.settable": "must be a list of machine keys",
        "steps[9].name": "no such step",
      },
      known,
    );
    expect(placed.fields["steps[1].timeout_s"]).toMatch(/> 0/);
    expect(placed.fields["steps[3].points[1][0]"]).toBe("times must increase");
    expect(placed.fields["steps[0]"]).toBe("duration_s: does not apply to kind cycle"); // the step's card
    expect(placed.fields["assessments[0].max"]).toBe("a bound is required");
    expect(placed.fields["assessments[7].within_s"]).toBe("must be > 0 s");
    expect(placed.fields["sequence.settable"]).toBeTruthy();
    expect(placed.general).toEqual(["steps[9].name: no such step"]);
  });

  it("resolves a limit to the campaign's level, else the bench's default", () => {
    const values = { "limits.shaft_torque.warn_Nm": "600" };
    const defaults = { "limits.shaft_torque.trip_Nm": 720, "limits.shaft_torque.warn_Nm": 620 };
    expect(resolveLimit("shaft_torque.warn", values, defaults)).toMatchObject({ value: 600, from: "campaign", unit: "N m" });
    expect(resolveLimit("shaft_torque.trip", values, defaults)).toMatchObject({ value: 720, from: "bench default" });
    expect(resolveLimit("motor_speed.trip", values, defaults)).toBeNull();
    expect(resolveLimit("nothing.warn", values, defaults)).toBeNull();
  });
});
