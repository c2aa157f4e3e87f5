import { describe, expect, it } from "vitest";
import { buildDocument, extraLimits, newDocument, valuesOf } from "../src/forms/campaignForm";

describe("campaign form model", () => {
  it("round-trips a document through the inputs", () => {
    const doc = newDocument("excavator-20t", "digging-90deg", "virtual-bench");
    doc.campaign.name = "c1";
    doc.limits = { motor_speed: { warn_rad_per_s: 215, trip_rad_per_s: 225 }, custom_key: 3 };
    const values = valuesOf(doc);
    expect(values["solver.dt_s"]).toBe("0.001");
    expect(values["limits.motor_speed.trip_rad_per_s"]).toBe("225");
    expect(values["limits.shaft_torque.trip_Nm"]).toBe("");
    const built = buildDocument(values, { "motor.rotor_inertia_kg_m2": "0.2", "fluid.density_kg_per_m3": "" }, extraLimits(doc));
    expect(built.errors).toEqual({});
    expect(built.doc!.solver?.dt_s).toBe(0.001);
    expect(built.doc!.campaign.repetitions).toBe(1);
    expect(built.doc!.machine_overrides).toEqual({ "motor.rotor_inertia_kg_m2": 0.2 });
    expect(built.doc!.limits).toEqual({ motor_speed: { warn_rad_per_s: 215, trip_rad_per_s: 225 }, custom_key: 3 });
    expect(built.doc!.bench!.start_virtual).toBe(true);
  });

  it("text that is not a number is an error at its field, before anything is sent", () => {
    const values = valuesOf(newDocument("m", "c", "b"));
    values["solver.dt_s"] = "1 ms";
    values["campaign.repetitions"] = "2.5";
    const built = buildDocument(values, { "motor.rotor_inertia_kg_m2": "abc" }, {});
    expect(built.doc).toBeNull();
    expect(Object.keys(built.errors).sort()).toEqual([
      "campaign.repetitions",
      "machine_overrides.motor.rotor_inertia_kg_m2",
      "solver.dt_s",
    ]);
  });

  it("accepts exponent notation and leaves empty optional limits to the defaults", () => {
    const values = valuesOf(newDocument("m", "c", "b"));
    values["solver.dt_s"] = "1e-3";
    values["limits.torque_slew_Nm_per_s"] = "";
    const built = buildDocument(values, {}, {});
    expect(built.doc!.solver?.dt_s).toBe(0.001);
    expect(built.doc!.limits).toEqual({});
  });
});
