import { describe, expect, it } from "vitest";
import { ApiError, errorFrom, placeFieldErrors } from "../src/api/errors";
import { relativeFieldErrors } from "../src/fielddata/fieldApi";
import { formOfToml, mappingToml } from "../src/fielddata/mappingFile";
import { type MappingForm, formOfMapping, guessMapping, mappingFieldNames, mappingOf, newMappingForm } from "../src/fielddata/mappingForm";
import { TomlError, readToml, writeToml } from "../src/fielddata/mappingToml";

/** A form as an engineer fills it for a CSV log of a 20 t excavator. */
function filledForm(): MappingForm {
  const f = newMappingForm();
  f.source = { time_channel: "t", time_unit: "ms", start_s: "2.5", end_s: "62.5" };
  f.resample = { sample_period_s: "0.01", gaps: "bridge", max_gap_s: "0.05", max_bridge_s: "0.5" };
  f.machine = { name: "excavator-20t" };
  f.inputs.boom_pilot_Pa = { ...f.inputs.boom_pilot_Pa, source: "channel", channel: "p_boom \"A\"", unit: "bar", scale: "1.02", offset: "-0.3" };
  f.inputs.arm_pilot_Pa = { ...f.inputs.arm_pilot_Pa, source: "channel", channel: "p_arm_in", unit: "MPa", minus_channel: "p_arm_out" };
  f.inputs.bucket_pilot_Pa = { ...f.inputs.bucket_pilot_Pa, source: "constant", constant: "0", unit: "Pa" };
  f.inputs.motor_speed_target_rad_per_s = { ...f.inputs.motor_speed_target_rad_per_s, source: "channel", channel: "n_swing", unit: "rpm", at: "upper_structure" };
  f.outputs = [
    { signal: "boom_stroke_m", channel: "s_boom", unit: "mm", scale: "", offset: "" },
    { signal: "swing_angle_rad", channel: "phi", unit: "deg", scale: "1", offset: "0.5" },
  ];
  return f;
}

describe("mapping form <-> mapping object <-> TOML", () => {
  it("keeps every typed field through the TOML file and back", () => {
    const form = filledForm();
    const { mapping, errors } = mappingOf(form);
    expect(errors).toEqual({});
    expect(mapping.source).toEqual({ time_channel: "t", time_unit: "ms", start_s: 2.5, end_s: 62.5 });
    expect(mapping.inputs.boom_pilot_Pa).toEqual({ channel: 'p_boom "A"', unit: "bar", scale: 1.02, offset: -0.3 });
    expect(mapping.inputs.bucket_pilot_Pa).toEqual({ constant: 0, unit: "Pa" });
    expect(mapping.inputs.motor_speed_target_rad_per_s?.at).toBe("upper_structure");
    expect(mapping.outputs.swing_angle_rad).toEqual({ channel: "phi", unit: "deg", scale: 1, offset: 0.5 });

    const toml = mappingToml(mapping);
    expect(toml).toContain("[inputs.boom_pilot_Pa]");
    expect(toml).toContain('channel = "p_boom \\"A\\""');
    expect(toml).toContain("[outputs.boom_stroke_m]");
    expect(readToml(toml)).toEqual(JSON.parse(JSON.stringify(mapping)));

    const back = formOfToml(toml);
    expect(back).toEqual(form);
    expect(mappingOf(back).mapping).toEqual(mapping);
  });

  it("leaves unmapped inputs and empty fields out (the server's defaults)", () => {
    const { mapping } = mappingOf(newMappingForm());
    expect(mapping).toEqual({ source: {}, resample: {}, machine: {}, inputs: {}, outputs: {} });
    expect(mappingToml(mapping)).toBe("\n");
  });

  it("reads a hand-written mapping file: comments, single quotes, quoted keys, integers", () => {
    const text = [
      "# measured on site, 2026-11-03",
      "[source]",
      "time_channel = 'Time'   # seconds",
      "end_s = 120",
      "",
      "[inputs.boom_pilot_Pa]",
      'channel = "Boom pilot"',
      'unit = "kPa"',
      '[outputs."boom_stroke_m"]',
      'channel = "Boom stroke"',
    ].join("\n");
    const form = formOfToml(text);
    expect(form.source.time_channel).toBe("Time");
    expect(form.source.end_s).toBe("120");
    expect(form.inputs.boom_pilot_Pa).toMatchObject({ source: "channel", channel: "Boom pilot", unit: "kPa" });
    expect(form.inputs.arm_pilot_Pa.source).toBe("none");
    expect(form.outputs).toEqual([{ signal: "boom_stroke_m", channel: "Boom stroke", unit: "", scale: "", offset: "" }]);
  });

  it("names the line it cannot read", () => {
    expect(() => readToml("[source]\ntime_channel = t")).toThrow(/line 2: cannot read the value "t"/); // strings are quoted
    expect(() => readToml("[source]\nstart_s = 1.2.3")).toThrow(/line 2: cannot read the value "1.2.3"/);
    expect(() => readToml("[source]\nstart_s = 1\nstart_s = 2")).toThrow(TomlError);
    expect(() => readToml("[[inputs]]")).toThrow(/line 1/);
    expect(() => readToml('a = "open')).toThrow(/unterminated string/);
  });

  it("writes numbers TOML reads back exactly", () => {
    const t = { a: { x: 1e-7, y: -0.3, z: 12, w: 1.5e20, s: "ü\\n", l: [1, 2.5, "b"] } };
    expect(readToml(writeToml(t))).toEqual(t);
  });

  it("marks a half-typed number at its field and a channel-less input", () => {
    const f = filledForm();
    f.inputs.boom_pilot_Pa.scale = "1,02";
    f.inputs.arm_pilot_Pa.channel = "";
    f.outputs[0]!.channel = "";
    const { errors } = mappingOf(f);
    expect(Object.keys(errors).sort()).toEqual(["inputs.arm_pilot_Pa.channel", "inputs.boom_pilot_Pa.scale", "outputs.boom_stroke_m.channel"]);
    expect(errors["inputs.boom_pilot_Pa.scale"]).toContain("1,02");
  });

  it("guesses the time channel and pilots from the channel names", () => {
    const g = guessMapping(newMappingForm(), [
      { name: "time", unit: "s" },
      { name: "Boom_Pilot_Pressure", unit: "bar" },
      { name: "arm pilot", unit: "bar" },
      { name: "other", unit: "" },
    ]);
    expect(g.source.time_channel).toBe("time");
    expect(g.inputs.boom_pilot_Pa).toMatchObject({ source: "channel", channel: "Boom_Pilot_Pressure", unit: "bar" });
    expect(g.inputs.arm_pilot_Pa.channel).toBe("arm pilot");
    expect(g.inputs.bucket_pilot_Pa.source).toBe("none");
  });

  it("takes the time column the server read (CSV, Parquet) over a guess", () => {
    const channels = [
      { name: "time", unit: "s" },
      { name: "p_boom", unit: "bar" },
    ];
    expect(guessMapping(newMappingForm(), channels, "Zeit").source.time_channel).toBe("Zeit");
    expect(guessMapping(newMappingForm(), channels, null).source.time_channel).toBe("time");
    const typed = newMappingForm();
    typed.source.time_channel = "t_ms";
    expect(guessMapping(typed, channels, "Zeit").source.time_channel).toBe("t_ms");
  });

  it("reads the mapping a cycle's provenance carries as TOML", () => {
    const f = formOfMapping(readToml('[machine]\nname = "excavator-13t"\n[inputs.motor_speed_target_rad_per_s]\nconstant = 0\n'));
    expect(f.machine.name).toBe("excavator-13t");
    expect(f.inputs.motor_speed_target_rad_per_s).toMatchObject({ source: "constant", constant: "0" });
  });
});

describe("field errors of the import at their inputs", () => {
  const body = {
    detail: [
      { loc: ["body", "mapping", "inputs", "boom_pilot_Pa", "unit"], field: "inputs.boom_pilot_Pa.unit", msg: "channel p_boom: unit 'bars' unknown (at 0.00 s)", type: "value_error" },
      { loc: ["body", "mapping", "outputs", "swing_angle_rad", "channel"], msg: "no channel 'phi2' in the log", type: "value_error" },
      { loc: ["body", "mapping", "resample"], field: "resample", msg: "a gap of 0.8 s in p_arm_in at 12.30 s", type: "value_error" },
      { loc: ["body", "mapping", "nonsense"], field: "nonsense", msg: "extra field", type: "extra_forbidden" },
    ],
  };

  it("puts each message at its field, a section's at its first input, the rest general", () => {
    const err = errorFrom(422, body);
    expect(err).toBeInstanceOf(ApiError);
    const form = filledForm();
    const placed = placeFieldErrors(relativeFieldErrors(err.fieldErrors, "mapping"), mappingFieldNames(form));
    expect(placed.fields["inputs.boom_pilot_Pa.unit"]).toBe("channel p_boom: unit 'bars' unknown (at 0.00 s)");
    expect(placed.fields["outputs.swing_angle_rad.channel"]).toBe("no channel 'phi2' in the log"); // from loc only
    expect(placed.fields["resample.sample_period_s"]).toContain("0.8 s");
    expect(placed.general).toEqual(["nonsense: extra field"]);
  });

  it("names list elements as the form does", () => {
    expect(relativeFieldErrors({ "document.parameters.0.min": "> 0", "signals[1].name": "unknown" }, "document")).toEqual({
      "parameters[0].min": "> 0",
      "signals[1].name": "unknown",
    });
  });

  it("the save's name error goes to the name field", () => {
    const err = errorFrom(409, { detail: [{ loc: ["body", "name"], field: "name", msg: "a cycle named digging-90deg exists", type: "conflict" }] });
    const placed = placeFieldErrors(relativeFieldErrors(err.fieldErrors, "mapping"), ["name", "title", ...mappingFieldNames(filledForm())]);
    expect(placed.fields.name).toContain("exists");
  });
});
