/**
 * The import page's mapping form: every input as the text typed (so a half-typed number stays),
 * named by the mapping's dotted field (`inputs.boom_pilot_Pa.unit`, `outputs.boom_stroke_m.channel`,
 * `source.start_s`) so each server error lands at its input; and the conversions
 * form -> mapping object (what the preview and save send, and the TOML file) -> form.
 */
import { CYCLE_INPUTS, type CycleInput, type InputMapping, type Mapping, type OutputMapping } from "./types";

/** Units an engineer may type (the server converts them to SI; the reader knows their aliases). */
export const UNIT_SUGGESTIONS = [
  "Pa", "kPa", "MPa", "bar", "psi",
  "m", "mm", "cm",
  "s", "ms", "us", "min",
  "rad", "deg",
  "rad_per_s", "rpm", "deg_per_s", "rad/s", "1/min", "deg/s",
  "Nm", "kN_m", "N", "kN", "L_per_min", "percent",
];

export const DEFAULT_SAMPLE_PERIOD_S = 0.01;
export const DEFAULT_MACHINE = "excavator-20t";

/** Where an input's values come from: a log channel, a constant, or nothing (the server's default). */
export type InputSource = "channel" | "constant" | "none";

export interface InputRow {
  source: InputSource;
  channel: string;
  unit: string;
  scale: string;
  offset: string;
  minus_channel: string;
  constant: string;
  at: string; // "", "motor" or "upper_structure" (the swing speed only)
}

export interface OutputRow {
  signal: string; // the model signal, e.g. boom_stroke_m
  channel: string;
  unit: string;
  scale: string;
  offset: string;
}

export interface MappingForm {
  source: { time_channel: string; time_unit: string; start_s: string; end_s: string };
  resample: { sample_period_s: string; gaps: string; max_gap_s: string; max_bridge_s: string };
  machine: { name: string };
  inputs: Record<CycleInput, InputRow>;
  outputs: OutputRow[];
}

export const emptyInput = (): InputRow => ({
  source: "none", channel: "", unit: "", scale: "", offset: "", minus_channel: "", constant: "", at: "",
});
export const emptyOutput = (signal = ""): OutputRow => ({ signal, channel: "", unit: "", scale: "", offset: "" });

export function newMappingForm(): MappingForm {
  return {
    source: { time_channel: "", time_unit: "", start_s: "", end_s: "" },
    resample: { sample_period_s: "", gaps: "", max_gap_s: "", max_bridge_s: "" },
    machine: { name: "" },
    inputs: Object.fromEntries(CYCLE_INPUTS.map((n) => [n, emptyInput()])) as Record<CycleInput, InputRow>,
    outputs: [],
  };
}

/** The dotted names of the form's inputs (for placeFieldErrors), in the order they show. */
export function mappingFieldNames(form: MappingForm): string[] {
  const names = [
    "source.time_channel", "source.time_unit", "source.start_s", "source.end_s",
    "resample.sample_period_s", "resample.gaps", "resample.max_gap_s", "resample.max_bridge_s",
    "machine.name",
  ];
  for (const n of CYCLE_INPUTS) {
    const row = form.inputs[n];
    const p = `inputs.${n}`;
    names.push(`${p}.channel`);
    if (row.source === "constant") names.push(`${p}.constant`);
    names.push(`${p}.unit`, `${p}.scale`, `${p}.offset`, `${p}.minus_channel`);
    if (n === "motor_speed_target_rad_per_s") names.push(`${p}.at`);
  }
  for (const o of form.outputs) {
    const p = `outputs.${o.signal}`;
    names.push(`${p}.channel`, `${p}.unit`, `${p}.scale`, `${p}.offset`);
  }
  return names;
}

/** A number typed at `field`, or undefined when empty; a text that is no number is an error there. */
function num(text: string, field: string, errors: Record<string, string>): number | undefined {
  const t = text.trim();
  if (!t) return undefined;
  const v = Number(t);
  if (!Number.isFinite(v)) {
    errors[field] = `"${t}" is not a number`;
    return undefined;
  }
  return v;
}

const put = <T extends object, K extends keyof T>(o: T, k: K, v: T[K] | undefined | "") => {
  if (v !== undefined && v !== "") o[k] = v as T[K];
};

/** The mapping object of the form (empty inputs left out: the server's defaults), and the form's own errors. */
export function mappingOf(form: MappingForm): { mapping: Mapping; errors: Record<string, string> } {
  const errors: Record<string, string> = {};
  const source: Mapping["source"] = {};
  put(source, "time_channel", form.source.time_channel.trim());
  put(source, "time_unit", form.source.time_unit as Mapping["source"]["time_unit"]);
  put(source, "start_s", num(form.source.start_s, "source.start_s", errors));
  put(source, "end_s", num(form.source.end_s, "source.end_s", errors));
  const resample: Mapping["resample"] = {};
  put(resample, "sample_period_s", num(form.resample.sample_period_s, "resample.sample_period_s", errors));
  put(resample, "gaps", form.resample.gaps as Mapping["resample"]["gaps"]);
  put(resample, "max_gap_s", num(form.resample.max_gap_s, "resample.max_gap_s", errors));
  put(resample, "max_bridge_s", num(form.resample.max_bridge_s, "resample.max_bridge_s", errors));
  const machine: Mapping["machine"] = {};
  put(machine, "name", form.machine.name.trim());
  const inputs: Mapping["inputs"] = {};
  for (const n of CYCLE_INPUTS) {
    const row = form.inputs[n];
    if (row.source === "none") continue;
    const p = `inputs.${n}`;
    const m: InputMapping = {};
    if (row.source === "constant") {
      const c = num(row.constant, `${p}.constant`, errors);
      if (c === undefined && !errors[`${p}.constant`]) errors[`${p}.constant`] = "a constant needs its value";
      put(m, "constant", c);
    } else {
      if (!row.channel) errors[`${p}.channel`] = "choose a channel (or a constant, or nothing)";
      put(m, "channel", row.channel);
      put(m, "minus_channel", row.minus_channel);
      put(m, "scale", num(row.scale, `${p}.scale`, errors));
      put(m, "offset", num(row.offset, `${p}.offset`, errors));
    }
    put(m, "unit", row.unit.trim());
    if (n === "motor_speed_target_rad_per_s") put(m, "at", row.at as InputMapping["at"]);
    inputs[n] = m;
  }
  const outputs: Mapping["outputs"] = {};
  for (const o of form.outputs) {
    const signal = o.signal.trim();
    if (!signal) continue;
    const p = `outputs.${signal}`;
    if (outputs[signal]) errors[`${p}.channel`] = `${signal} is mapped twice`;
    if (!o.channel) errors[`${p}.channel`] = "choose the measured channel";
    const m: OutputMapping = { channel: o.channel };
    put(m, "unit", o.unit.trim());
    put(m, "scale", num(o.scale, `${p}.scale`, errors));
    put(m, "offset", num(o.offset, `${p}.offset`, errors));
    outputs[signal] = m;
  }
  return { mapping: { source, resample, machine, inputs, outputs }, errors };
}

const str = (v: unknown): string => (v === undefined || v === null ? "" : String(v));
const obj = (v: unknown): Record<string, unknown> => (typeof v === "object" && v !== null && !Array.isArray(v) ? (v as Record<string, unknown>) : {});

/** The form of a mapping object (from a TOML file, or a cycle's provenance); unknown keys are ignored. */
export function formOfMapping(raw: unknown): MappingForm {
  const m = obj(raw);
  const form = newMappingForm();
  const source = obj(m.source);
  const resample = obj(m.resample);
  form.source = { time_channel: str(source.time_channel), time_unit: str(source.time_unit), start_s: str(source.start_s), end_s: str(source.end_s) };
  form.resample = {
    sample_period_s: str(resample.sample_period_s),
    gaps: str(resample.gaps),
    max_gap_s: str(resample.max_gap_s),
    max_bridge_s: str(resample.max_bridge_s),
  };
  form.machine = { name: str(obj(m.machine).name) };
  const inputs = obj(m.inputs);
  for (const n of CYCLE_INPUTS) {
    if (!(n in inputs)) continue;
    const i = obj(inputs[n]);
    form.inputs[n] = {
      source: i.constant !== undefined ? "constant" : "channel",
      channel: str(i.channel),
      unit: str(i.unit),
      scale: str(i.scale),
      offset: str(i.offset),
      minus_channel: str(i.minus_channel),
      constant: str(i.constant),
      at: str(i.at),
    };
  }
  form.outputs = Object.entries(obj(m.outputs)).map(([signal, v]) => {
    const o = obj(v);
    return { signal, channel: str(o.channel), unit: str(o.unit), scale: str(o.scale), offset: str(o.offset) };
  });
  return form;
}

/**
 * A first guess of the mapping from the channel names (a channel named like the input or
 * signal). The time channel is the column the server read as the time axis of a CSV or Parquet
 * log (`LogUpload.time_channel`, not among the channels), else a channel named like time.
 */
export function guessMapping(
  form: MappingForm,
  channels: { name: string; unit: string }[],
  timeChannel?: string | null,
): MappingForm {
  const norm = (s: string) => s.toLowerCase().replace(/[^a-z0-9]/g, "");
  const find = (...words: string[]) => channels.find((c) => words.every((w) => norm(c.name).includes(w)));
  const next: MappingForm = structuredCloneForm(form);
  const time = timeChannel || channels.find((c) => ["t", "time", "times", "timestamp"].includes(norm(c.name)))?.name;
  if (time && !next.source.time_channel) next.source.time_channel = time;
  const guesses: Record<CycleInput, string[]> = {
    boom_pilot_Pa: ["boom", "pilot"],
    arm_pilot_Pa: ["arm", "pilot"],
    bucket_pilot_Pa: ["bucket", "pilot"],
    motor_speed_target_rad_per_s: ["speed", "target"],
  };
  for (const n of CYCLE_INPUTS) {
    const c = find(...guesses[n]!);
    if (c && next.inputs[n].source === "none") next.inputs[n] = { ...next.inputs[n], source: "channel", channel: c.name, unit: c.unit };
  }
  return next;
}

function structuredCloneForm(f: MappingForm): MappingForm {
  return {
    source: { ...f.source },
    resample: { ...f.resample },
    machine: { ...f.machine },
    inputs: Object.fromEntries(CYCLE_INPUTS.map((n) => [n, { ...f.inputs[n] }])) as Record<CycleInput, InputRow>,
    outputs: f.outputs.map((o) => ({ ...o })),
  };
}
