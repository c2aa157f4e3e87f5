/**
 * The mapping form: the source (time channel and unit, window), the resampling, the machine, one
 * row per cycle input (a channel or a constant, its unit, scale, offset, an optional channel to
 * subtract, and for the swing speed where it is measured) and the output rows (model signal,
 * measured channel, unit). Every input is named by its mapping field, its error below it.
 */
import { TextField } from "../components/TextField";
import { UNIT_SUGGESTIONS, emptyOutput, type InputRow, type InputSource, type MappingForm, type OutputRow } from "./mappingForm";
import { CYCLE_INPUTS, type CycleInput, type LogChannel, OUTPUT_SIGNALS } from "./types";

interface Props {
  form: MappingForm;
  channels: LogChannel[];
  /** the column the server read as the time axis (CSV/Parquet; null for MF4) */
  timeChannel?: string | null | undefined;
  errors: Record<string, string>;
  disabled: boolean;
  onChange: (form: MappingForm) => void;
}

/** The "From" choice that means a constant instead of a channel. */
const CONSTANT = "__constant__";

const INPUT_LABELS: Record<CycleInput, string> = {
  boom_pilot_Pa: "Boom pilot pressure",
  arm_pilot_Pa: "Arm pilot pressure",
  bucket_pilot_Pa: "Bucket pilot pressure",
  motor_speed_target_rad_per_s: "Swing motor speed target",
};

function ChannelOptions({ channels, empty }: { channels: LogChannel[]; empty: string }) {
  return (
    <>
      <option value="">{empty}</option>
      {channels.map((c) => (
        <option key={c.name} value={c.name}>
          {c.name}
          {c.unit ? ` [${c.unit}]` : ""}
        </option>
      ))}
    </>
  );
}

export function MappingEditor({ form, channels, timeChannel, errors, disabled, onChange }: Props) {
  const setSection = <S extends "source" | "resample" | "machine">(s: S, k: keyof MappingForm[S], v: string) =>
    onChange({ ...form, [s]: { ...form[s], [k]: v } });
  const setInput = (n: CycleInput, patch: Partial<InputRow>) => onChange({ ...form, inputs: { ...form.inputs, [n]: { ...form.inputs[n], ...patch } } });
  const setOutput = (i: number, patch: Partial<OutputRow>) => onChange({ ...form, outputs: form.outputs.map((o, j) => (j === i ? { ...o, ...patch } : o)) });
  const unitOf = (name: string) => channels.find((c) => c.name === name)?.unit ?? "";
  const used = new Set(form.outputs.map((o) => o.signal));
  const f = (path: string) => errors[path];

  return (
    <div class="mapping-editor" data-testid="mapping-editor">
      <datalist id="unit-suggestions">
        {UNIT_SUGGESTIONS.map((u) => (
          <option key={u} value={u} />
        ))}
      </datalist>
      <fieldset>
        <legend>Source</legend>
        <div class="mapping-grid">
          <TextField
            name="source.time_channel"
            label="Time column"
            list="time-channels"
            value={form.source.time_channel}
            placeholder="e.g. t"
            hint="CSV/Parquet: required (the server reads it as the time axis, so it is not listed among the channels); MF4: optional"
            error={f("source.time_channel")}
            disabled={disabled}
            onInput={(v) => setSection("source", "time_channel", v)}
          />
          <datalist id="time-channels">
            {[...new Set([...(timeChannel ? [timeChannel] : []), "t", "time", "time_s", "timestamp", ...channels.map((c) => c.name)])].map((n) => (
              <option key={n} value={n} />
            ))}
          </datalist>
          <TextField name="source.time_unit" label="Time unit" type="select" value={form.source.time_unit} error={f("source.time_unit")} disabled={disabled} onInput={(v) => setSection("source", "time_unit", v)}>
            {["", "s", "ms", "us", "min"].map((u) => (
              <option key={u} value={u}>
                {u || "default (s)"}
              </option>
            ))}
          </TextField>
          <TextField name="source.start_s" label="Start [s]" value={form.source.start_s} placeholder="log start" error={f("source.start_s")} disabled={disabled} onInput={(v) => setSection("source", "start_s", v)} />
          <TextField name="source.end_s" label="End [s]" value={form.source.end_s} placeholder="log end" error={f("source.end_s")} disabled={disabled} onInput={(v) => setSection("source", "end_s", v)} />
        </div>
      </fieldset>
      <fieldset>
        <legend>Resampling and machine</legend>
        <div class="mapping-grid">
          <TextField name="resample.sample_period_s" label="Sample period [s]" value={form.resample.sample_period_s} placeholder="0.01" error={f("resample.sample_period_s")} disabled={disabled} onInput={(v) => setSection("resample", "sample_period_s", v)} />
          <TextField name="resample.gaps" label="Gaps in a channel" type="select" value={form.resample.gaps} error={f("resample.gaps")} disabled={disabled} onInput={(v) => setSection("resample", "gaps", v)}>
            <option value="">default</option>
            <option value="refuse">refuse (an error names the gap)</option>
            <option value="bridge">bridge (linear, listed)</option>
          </TextField>
          <TextField name="resample.max_gap_s" label="Longest sample gap [s]" value={form.resample.max_gap_s} placeholder="default" error={f("resample.max_gap_s")} disabled={disabled} onInput={(v) => setSection("resample", "max_gap_s", v)} />
          <TextField name="resample.max_bridge_s" label="Longest bridged gap [s]" value={form.resample.max_bridge_s} placeholder="default" error={f("resample.max_bridge_s")} disabled={disabled} onInput={(v) => setSection("resample", "max_bridge_s", v)} />
          <TextField name="machine.name" label="Machine" value={form.machine.name} placeholder="excavator-20t" error={f("machine.name")} disabled={disabled} onInput={(v) => setSection("machine", "name", v)} />
        </div>
      </fieldset>
      <fieldset>
        <legend>Cycle inputs (SI in the cycle: Pa, rad/s; the unit is the channel's)</legend>
        {CYCLE_INPUTS.map((n) => {
          const row = form.inputs[n];
          const p = `inputs.${n}`;
          return (
            <div class="mapping-row" key={n} data-testid={`input-${n}`}>
              <h3>
                {INPUT_LABELS[n]} <code>{n}</code>
              </h3>
              <TextField
                name={`${p}.channel`}
                label="From"
                type="select"
                value={row.source === "channel" ? row.channel : row.source === "constant" ? CONSTANT : ""}
                error={f(`${p}.channel`)}
                disabled={disabled}
                onInput={(v) => {
                  const source: InputSource = v === CONSTANT ? "constant" : v ? "channel" : "none";
                  const channel = source === "channel" ? v : "";
                  setInput(n, { source, channel, unit: source === "channel" && !row.unit ? unitOf(v) : row.unit });
                }}
              >
                <option value="">not mapped yet</option>
                <option value={CONSTANT}>a constant</option>
                {channels.map((c) => (
                  <option key={c.name} value={c.name}>
                    {c.name}
                    {c.unit ? ` [${c.unit}]` : ""}
                  </option>
                ))}
              </TextField>
              {row.source === "constant" ? (
                <TextField name={`${p}.constant`} label="Constant" value={row.constant} error={f(`${p}.constant`)} disabled={disabled} onInput={(v) => setInput(n, { constant: v })} />
              ) : null}
              <TextField name={`${p}.unit`} label="Unit" list="unit-suggestions" value={row.unit} placeholder="SI" error={f(`${p}.unit`)} disabled={disabled || row.source === "none"} onInput={(v) => setInput(n, { unit: v })} />
              {row.source === "channel" ? (
                <>
                  <TextField name={`${p}.scale`} label="Scale" value={row.scale} placeholder="1" error={f(`${p}.scale`)} disabled={disabled} onInput={(v) => setInput(n, { scale: v })} />
                  <TextField name={`${p}.offset`} label="Offset" value={row.offset} placeholder="0" error={f(`${p}.offset`)} disabled={disabled} onInput={(v) => setInput(n, { offset: v })} />
                  <TextField name={`${p}.minus_channel`} label="Minus channel" type="select" value={row.minus_channel} error={f(`${p}.minus_channel`)} disabled={disabled} onInput={(v) => setInput(n, { minus_channel: v })}>
                    <ChannelOptions channels={channels} empty="none" />
                  </TextField>
                </>
              ) : null}
              {n === "motor_speed_target_rad_per_s" && row.source !== "none" ? (
                <TextField name={`${p}.at`} label="Measured at" type="select" value={row.at} error={f(`${p}.at`)} disabled={disabled} onInput={(v) => setInput(n, { at: v })}>
                  <option value="">default (motor)</option>
                  <option value="motor">the motor shaft</option>
                  <option value="upper_structure">the upper structure (times the reducer ratio)</option>
                </TextField>
              ) : null}
            </div>
          );
        })}
      </fieldset>
      <fieldset>
        <legend>Measured outputs (the reference a run is compared with)</legend>
        <datalist id="output-signals">
          {OUTPUT_SIGNALS.map((s) => (
            <option key={s} value={s} />
          ))}
        </datalist>
        {form.outputs.map((o, i) => {
          const p = `outputs.${o.signal}`;
          return (
            <div class="mapping-row output-row" key={i} data-testid="output-row">
              <TextField name={`output-signal-${i}`} label="Model signal" list="output-signals" value={o.signal} disabled={disabled} onInput={(v) => setOutput(i, { signal: v })} />
              <TextField
                name={`${p}.channel`}
                label="Measured channel"
                type="select"
                value={o.channel}
                error={f(`${p}.channel`)}
                disabled={disabled}
                onInput={(v) => setOutput(i, { channel: v, unit: o.unit || unitOf(v) })}
              >
                <ChannelOptions channels={channels} empty="choose…" />
              </TextField>
              <TextField name={`${p}.unit`} label="Unit" list="unit-suggestions" value={o.unit} placeholder="SI" error={f(`${p}.unit`)} disabled={disabled} onInput={(v) => setOutput(i, { unit: v })} />
              <TextField name={`${p}.scale`} label="Scale" value={o.scale} placeholder="1" error={f(`${p}.scale`)} disabled={disabled} onInput={(v) => setOutput(i, { scale: v })} />
              <TextField name={`${p}.offset`} label="Offset" value={o.offset} placeholder="0" error={f(`${p}.offset`)} disabled={disabled} onInput={(v) => setOutput(i, { offset: v })} />
              <button type="button" class="small" disabled={disabled} aria-label={`Remove ${o.signal || "this output"}`} onClick={() => onChange({ ...form, outputs: form.outputs.filter((_, j) => j !== i) })}>
                Remove
              </button>
            </div>
          );
        })}
        <button
          type="button"
          class="small"
          data-testid="add-output"
          disabled={disabled}
          onClick={() => onChange({ ...form, outputs: [...form.outputs, emptyOutput(OUTPUT_SIGNALS.find((s) => !used.has(s)) ?? "")] })}
        >
          Add a measured output
        </button>
      </fieldset>
    </div>
  );
}
