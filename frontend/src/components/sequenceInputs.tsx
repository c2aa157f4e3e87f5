/**
 * The inputs of the sequence editor: one key of a step or an assessment (named by the server's
 * field, its message below it), a message at a whole step or list, a speed profile's points as
 * a table, and which keys show (those that apply only with another key's value show then, or
 * when set, or when the server refused them).
 */
import type { JSX } from "preact";
import type { KeySpec, SequenceModel, StepModel } from "../forms/sequenceForm";
import { fieldId } from "./Field";

export interface SequenceEditorProps {
  model: SequenceModel;
  onChange: (m: SequenceModel) => void;
  errors: Record<string, string>;
  disabled: boolean;
  cycles: string[];
  parameters: string[]; // machine keys (for the settable list)
  limitValues: Record<string, string>; // the form's texts of limits.*
  limitDefaults: Record<string, number | null | undefined>; // the bench's defaults of limits.*
  campaignCycle: string;
}

export function PointsTable({ step, at, errors, disabled, onChange }: { step: StepModel; at: string; errors: Record<string, string>; disabled: boolean; onChange: (p: [string, string][]) => void }) {
  const set = (j: number, k: 0 | 1, v: string) => onChange(step.points.map((p, i) => (i === j ? (k === 0 ? [v, p[1]] : [p[0], v]) : p)));
  const cellErr = (j: number, k: number) => errors[`${at}.points[${j}][${k}]`];
  const rowErr = (j: number) => errors[`${at}.points[${j}]`];
  return (
    <div class={`field points ${errors[`${at}.points`] ? "invalid" : ""}`} data-field={`${at}.points`}>
      <span>Points (speed linear between them; the first at 0 s)</span>
      <table class="list compact points-table">
        <thead>
          <tr>
            <th scope="col">#</th>
            <th scope="col">t [s]</th>
            <th scope="col">speed [rad/s]</th>
            <th scope="col" />
          </tr>
        </thead>
        <tbody>
          {step.points.map((p, j) => (
            // biome-ignore lint/suspicious/noArrayIndexKey: rows are positions in the profile
            <tr key={j} class={cellErr(j, 0) || cellErr(j, 1) || rowErr(j) ? "invalid" : ""}>
              <td>{j + 1}</td>
              {([0, 1] as const).map((k) => (
                <td key={k} data-field={`${at}.points[${j}][${k}]`}>
                  <input
                    id={fieldId(`${at}.points[${j}][${k}]`)}
                    name={`${at}.points[${j}][${k}]`}
                    type="text"
                    inputMode="decimal"
                    value={p[k]}
                    disabled={disabled}
                    aria-label={`point ${j + 1} ${k === 0 ? "time [s]" : "speed [rad/s]"}`}
                    aria-invalid={cellErr(j, k) ? true : undefined}
                    onInput={(e) => set(j, k, (e.target as HTMLInputElement).value)}
                  />
                </td>
              ))}
              <td>
                <button type="button" class="small icon danger-text" disabled={disabled || step.points.length <= 2} aria-label={`Remove point ${j + 1}`} onClick={() => onChange(step.points.filter((_, i) => i !== j))}>
                  ✕
                </button>
              </td>
            </tr>
          ))}
        </tbody>
      </table>
      {step.points.map((_, j) =>
        [0, 1].map((k) =>
          cellErr(j, k) ? (
            <span key={`${j}-${k}`} class="field-error" role="alert" data-field-error={`${at}.points[${j}][${k}]`}>
              point {j + 1} {k === 0 ? "t" : "speed"}: {cellErr(j, k)}
            </span>
          ) : null,
        ),
      )}
      {step.points.map((_, j) => (rowErr(j) ? <span key={`r${j}`} class="field-error" role="alert">point {j + 1}: {rowErr(j)}</span> : null))}
      <button
        type="button"
        class="small"
        disabled={disabled}
        onClick={() => {
          const last = step.points.at(-1);
          const t = Number(last?.[0] ?? 0);
          onChange([...step.points, [String(Number.isFinite(t) ? t + 1 : ""), last?.[1] ?? "0"]]);
        }}
      >
        Add a point
      </button>
      <FieldError at={`${at}.points`} errors={errors} />
    </div>
  );
}

export interface KeyInputProps {
  at: string;
  spec: KeySpec;
  value: string;
  errors: Record<string, string>;
  disabled: boolean;
  options?: readonly string[] | undefined;
  emptyText?: string | undefined; // the text of the "" option
  list?: string | undefined;
  onInput: (v: string) => void;
}

export function KeyInput({ at, spec, value, errors, disabled, options, emptyText, list, onInput }: KeyInputProps) {
  const id = fieldId(at);
  const error = errors[at];
  const errId = `${id}-error`;
  const common = { id, name: at, disabled, "aria-invalid": error ? true : undefined, "aria-describedby": error ? errId : undefined };
  let input: JSX.Element;
  if (spec.kind === "bool") {
    input = <input {...common} type="checkbox" checked={value === "true"} onChange={(e) => onInput((e.target as HTMLInputElement).checked ? "true" : "false")} />;
  } else if (spec.kind === "select") {
    const opts = options ?? spec.options ?? [];
    input = (
      <select {...common} value={value} onChange={(e) => onInput((e.target as HTMLSelectElement).value)}>
        {!opts.includes(value) ? <option value={value}>{value === "" ? "—" : `${value} (unknown)`}</option> : null}
        {opts.map((o) => (
          <option key={o} value={o}>
            {o === "" ? `default: ${emptyText ?? "the server's"}` : o}
          </option>
        ))}
      </select>
    );
  } else {
    input = (
      <input
        {...common}
        type="text"
        list={list}
        inputMode={spec.kind === "float" || spec.kind === "int" ? "decimal" : "text"}
        placeholder={spec.placeholder ?? ""}
        value={value}
        onInput={(e) => onInput((e.target as HTMLInputElement).value)}
      />
    );
  }
  return (
    <div class={`field ${spec.kind === "bool" ? "check" : ""} ${error ? "invalid" : ""} key-${spec.key}`} data-field={at}>
      <label for={id}>
        {spec.label}
        {spec.unit ? <span class="unit"> [{spec.unit}]</span> : null}
      </label>
      {input}
      {spec.hint ? <span class="hint">{spec.hint}</span> : null}
      {error ? (
        <span class="field-error" id={errId} role="alert" data-field-error={at}>
          {error}
        </span>
      ) : null}
    </div>
  );
}

/** Keys that apply only with another key's value are shown then (or when set, or refused). */
const ONLY_WITH: Record<string, (f: Record<string, string>) => boolean> = {
  level: (f) => f.statistic === "time_above", // an assessment's (a wait step's has no statistic)
  abs: (f) => f.statistic === "time_above",
  tolerance: (f) => f.statistic === "settling_time",
  within_s: (f) => f.expect === "trip",
  value: (f) => f.fault === undefined || f.fault === "speed_offset", // a fault's speed offset
};

export function shown(key: string, f: Record<string, string>, errors: Record<string, string>, at: string): boolean {
  const rule = ONLY_WITH[key];
  if (!rule || !("statistic" in f || "fault" in f || "expect" in f)) return true;
  return rule(f) || ((f[key] ?? "") !== "" && f[key] !== "false") || errors[`${at}.${key}`] !== undefined;
}

export function FieldError({ at, errors }: { at: string; errors: Record<string, string> }) {
  const e = errors[at];
  return e ? (
    <span class="field-error block" role="alert" data-field-error={at}>
      {at}: {e}
    </span>
  ) : null;
}
