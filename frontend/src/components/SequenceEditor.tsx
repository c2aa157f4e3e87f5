/**
 * The campaign form's test sequence: the steps in playing order (add by kind, remove, move up
 * and down, each kind's keys with units, a speed profile's points as a table), the machine keys
 * set_parameter steps may write (`[sequence] settable`), and the assessments grouped under the
 * step they judge (or the whole run), a `limit` bound showing the level it resolves to from the
 * form's safety limits (the one limit spec). Every input is named by the server's field
 * (`steps[2].duration_s`, `assessments[0].max`), where its 422 message shows.
 */
import type { JSX } from "preact";
import { useState } from "preact/hooks";
import {
  ASSESSMENT_COMMON,
  ASSESSMENT_KEYS,
  ASSESSMENT_KINDS,
  type AssessmentKind,
  type AssessmentModel,
  BOUNDED,
  type KeySpec,
  PLANT_SIGNALS,
  STEP_KEYS,
  STEP_KINDS,
  STEP_KIND_TEXT,
  type SequenceModel,
  type StepKind,
  type StepModel,
  TRACE_SIGNALS,
  assessmentGroups,
  limitChoices,
  move,
  newAssessment,
  newStep,
  removeStep,
  renameStep,
  resolveLimit,
} from "../forms/sequenceForm";
import { fieldId } from "./Field";

interface Props {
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

function nominal(s: StepModel): string {
  const n = (k: string) => Number(s.fields[k] ?? "");
  if (s.kind === "hold" || s.kind === "fault") return Number.isFinite(n("duration_s")) && s.fields.duration_s ? `${n("duration_s")} s` : "";
  if (s.kind === "wait") return s.fields.timeout_s ? `at most ${n("timeout_s")} s` : "";
  if (s.kind === "speed_profile") {
    const last = Number(s.points.at(-1)?.[0] ?? "");
    return Number.isFinite(last) ? `${last} s` : "";
  }
  if (s.kind === "set_parameter") return "no time";
  return `${s.fields.repetitions || 1} × the cycle`;
}

export function SequenceEditor(props: Props) {
  const { model, onChange, errors, disabled } = props;
  const [addKind, setAddKind] = useState<StepKind>("hold");
  const hasErrors = Object.keys(errors).some((k) => k.startsWith("steps") || k.startsWith("assessments") || k.startsWith("sequence"));
  const empty = !model.steps.length && !model.assessments.length;
  const [open, setOpen] = useState(!empty);
  const isOpen = open || hasErrors;

  const setStep = (i: number, s: StepModel) => onChange({ ...model, steps: model.steps.map((x, k) => (k === i ? s : x)) });
  const setStepField = (i: number, key: string, v: string) => {
    const s = model.steps[i]!;
    setStep(i, { ...s, fields: { ...s.fields, [key]: v } });
  };
  const setAssessment = (i: number, a: AssessmentModel) =>
    onChange({ ...model, assessments: model.assessments.map((x, k) => (k === i ? a : x)) });

  const stepCount = model.steps.length;
  const summary = empty
    ? "no steps: the cycle is played"
    : `${stepCount} step${stepCount === 1 ? "" : "s"}, ${model.assessments.length} assessment${model.assessments.length === 1 ? "" : "s"}`;

  return (
    <fieldset class="sequence-editor" data-testid="sequence-editor">
      <legend>Test sequence</legend>
      <details open={isOpen} onToggle={(e) => setOpen((e.target as HTMLDetailsElement).open)}>
        <summary data-testid="sequence-summary">
          {summary}
          {empty ? <span class="hint"> — add a step to make the campaign a test with a verdict</span> : null}
        </summary>
        <FieldError at="steps" errors={errors} />
        <ol class="step-list" data-testid="step-list">
          {model.steps.map((s, i) => (
            <li key={s.uid} class={`step-card ${errors[`steps[${i}]`] ? "invalid" : ""}`} data-step={i} data-testid={`step-${i}`}>
              <div class="step-head">
                <span class="step-no" title="playing order">{i + 1}</span>
                <span class={`step-kind kind-${s.kind}`} title={STEP_KIND_TEXT[s.kind]}>
                  {s.kind}
                </span>
                <KeyInput
                  at={`steps[${i}].name`}
                  spec={{ key: "name", label: "Name", kind: "text" }}
                  value={s.name}
                  errors={errors}
                  disabled={disabled}
                  onInput={(v) => onChange(renameStep(model, i, v))}
                />
                <span class="step-nominal hint">{nominal(s)}</span>
                <span class="step-buttons">
                  <button type="button" class="small icon" disabled={disabled || i === 0} aria-label={`Move step ${i + 1} up`} title="Move up" onClick={() => onChange({ ...model, steps: move(model.steps, i, -1) })}>
                    ↑
                  </button>
                  <button type="button" class="small icon" disabled={disabled || i === stepCount - 1} aria-label={`Move step ${i + 1} down`} title="Move down" onClick={() => onChange({ ...model, steps: move(model.steps, i, 1) })}>
                    ↓
                  </button>
                  <button
                    type="button"
                    class="small icon danger-text"
                    disabled={disabled}
                    aria-label={`Remove step ${i + 1}`}
                    title="Remove the step"
                    onClick={() => {
                      const judged = model.assessments.filter((a) => a.step === s.name && s.name !== "").length;
                      const drop = judged > 0 && window.confirm(`Remove the ${judged} assessment(s) of step "${s.name}" too?`);
                      onChange(removeStep(model, i, drop));
                    }}
                  >
                    ✕
                  </button>
                </span>
              </div>
              <FieldError at={`steps[${i}]`} errors={errors} />
              <FieldError at={`steps[${i}].kind`} errors={errors} />
              <div class="step-fields">
                {STEP_KEYS[s.kind].filter((spec) => shown(spec.key, s.fields, errors, `steps[${i}]`)).map((spec) => (
                  <KeyInput
                    key={spec.key}
                    at={`steps[${i}].${spec.key}`}
                    spec={spec}
                    value={s.fields[spec.key] ?? ""}
                    errors={errors}
                    disabled={disabled}
                    options={
                      spec.key === "cycle"
                        ? ["", ...props.cycles]
                        : spec.key === "parameter"
                          ? ["", ...model.settable.filter((x) => x.trim() !== "")]
                          : spec.key === "op"
                            ? ["<", ">"]
                            : undefined
                    }
                    emptyText={spec.key === "cycle" ? `the campaign's (${props.campaignCycle})` : spec.key === "on_timeout" ? "stop" : undefined}
                    list={spec.kind === "signal" ? "plant-signals" : undefined}
                    onInput={(v) => setStepField(i, spec.key, v)}
                  />
                ))}
                {s.kind === "speed_profile" ? (
                  <PointsTable step={s} at={`steps[${i}]`} errors={errors} disabled={disabled} onChange={(points) => setStep(i, { ...s, points })} />
                ) : null}
              </div>
            </li>
          ))}
        </ol>
        <div class="add-row">
          <label>
            <span class="sr-only">Kind of the new step</span>
            <select value={addKind} disabled={disabled} data-testid="add-step-kind" aria-label="Kind of the new step" onChange={(e) => setAddKind((e.target as HTMLSelectElement).value as StepKind)}>
              {STEP_KINDS.map((k) => (
                <option key={k} value={k}>
                  {k} — {STEP_KIND_TEXT[k]}
                </option>
              ))}
            </select>
          </label>
          <button type="button" class="small" disabled={disabled} data-testid="add-step" onClick={() => onChange({ ...model, steps: [...model.steps, newStep(addKind, model.steps)] })}>
            Add step
          </button>
        </div>

        <Settable {...props} />

        <h3 class="sequence-sub">Assessments (judged when the run ends)</h3>
        <FieldError at="assessments" errors={errors} />
        {assessmentGroups(model).map((g) => (
          <AssessmentGroup key={g.step || "(run)"} group={g} {...props} setAssessment={setAssessment} />
        ))}
      </details>
      <datalist id="plant-signals">
        {PLANT_SIGNALS.map((s) => (
          <option key={s} value={s} />
        ))}
      </datalist>
      <datalist id="trace-signals">
        {TRACE_SIGNALS.map((s) => (
          <option key={s} value={s} />
        ))}
      </datalist>
    </fieldset>
  );
}

function Settable({ model, onChange, errors, disabled, parameters }: Props) {
  const set = (list: string[]) => onChange({ ...model, settable: list });
  return (
    <div class="settable" data-field="sequence.settable">
      <h3 class="sequence-sub">Settable machine keys ([sequence] settable: what set_parameter steps may write)</h3>
      {model.settable.length === 0 ? <p class="hint">None: no set_parameter step can write the running plant.</p> : null}
      <ul class="settable-list">
        {model.settable.map((k, j) => (
          // biome-ignore lint/suspicious/noArrayIndexKey: the rows are positions of a list of texts
          <li key={j}>
            <input
              type="text"
              list="machine-keys"
              value={k}
              disabled={disabled}
              aria-label={`Settable key ${j + 1}`}
              aria-invalid={errors["sequence.settable"] ? true : undefined}
              data-testid={`settable-${j}`}
              onInput={(e) => set(model.settable.map((x, i) => (i === j ? (e.target as HTMLInputElement).value : x)))}
            />
            <button type="button" class="small icon danger-text" disabled={disabled} aria-label={`Remove settable key ${j + 1}`} onClick={() => set(model.settable.filter((_, i) => i !== j))}>
              ✕
            </button>
          </li>
        ))}
      </ul>
      <button type="button" class="small" disabled={disabled} onClick={() => set([...model.settable, ""])}>
        Add a settable key
      </button>
      <FieldError at="sequence.settable" errors={errors} />
      <FieldError at="sequence" errors={errors} />
      <datalist id="machine-keys">
        {parameters.map((p) => (
          <option key={p} value={p} />
        ))}
      </datalist>
    </div>
  );
}

interface GroupProps extends Props {
  group: ReturnType<typeof assessmentGroups>[number];
  setAssessment: (i: number, a: AssessmentModel) => void;
}

function AssessmentGroup({ group, model, onChange, errors, disabled, setAssessment, limitValues, limitDefaults }: GroupProps) {
  const [kind, setKind] = useState<AssessmentKind>("statistic");
  const stepIndex = model.steps.findIndex((s) => s.name === group.step);
  const step = model.steps[stepIndex];
  const title =
    group.step === ""
      ? "Whole run"
      : step
        ? `Step ${stepIndex + 1}: ${step.name} (${step.kind})`
        : `Step "${group.step}" (not in the sequence)`;
  if (!group.known && !group.items.length) return null;
  const steps = model.steps.map((s) => s.name);
  return (
    <section class={`assess-group ${group.known ? "" : "unknown"}`} data-testid={`assess-group-${group.step || "run"}`}>
      <div class="assess-group-head">
        <h4>
          {title} <span class="hint">{group.items.length ? `${group.items.length} assessment${group.items.length === 1 ? "" : "s"}` : "no assessment"}</span>
        </h4>
        {group.known ? (
          <span class="add-row">
            <select value={kind} disabled={disabled} aria-label={`Kind of a new assessment of ${title}`} data-testid={`add-assessment-kind-${group.step || "run"}`} onChange={(e) => setKind((e.target as HTMLSelectElement).value as AssessmentKind)}>
              {ASSESSMENT_KINDS.map((k) => (
                <option key={k} value={k}>
                  {k}
                </option>
              ))}
            </select>
            <button
              type="button"
              class="small"
              disabled={disabled}
              data-testid={`add-assessment-${group.step || "run"}`}
              onClick={() => onChange({ ...model, assessments: [...model.assessments, newAssessment(kind, group.step, model.assessments)] })}
            >
              Add assessment
            </button>
          </span>
        ) : null}
      </div>
      {group.items.map(({ a, index: i }) => {
        const at = `assessments[${i}]`;
        const setF = (key: string, v: string) => setAssessment(i, { ...a, fields: { ...a.fields, [key]: v } });
        const b = BOUNDED[a.kind];
        const limit = (a.fields.limit ?? "").trim();
        const resolved = limit ? resolveLimit(limit, limitValues, limitDefaults) : null;
        const field = (spec: KeySpec, extra: Partial<KeyInputProps> = {}) => (
          <KeyInput key={spec.key} at={`${at}.${spec.key}`} spec={spec} value={a.fields[spec.key] ?? ""} errors={errors} disabled={disabled} onInput={(v) => setF(spec.key, v)} {...extra} />
        );
        return (
          <div class={`assess-card ${errors[at] ? "invalid" : ""}`} key={a.uid} data-assessment={i} data-testid={`assessment-${i}`}>
            <div class="assess-head">
              <span class={`step-kind akind-${a.kind}`}>{a.kind}</span>
              {field(ASSESSMENT_COMMON[0]!)}
              {field(ASSESSMENT_COMMON[1]!)}
              <button type="button" class="small icon danger-text" disabled={disabled} aria-label={`Remove assessment ${a.fields.id || i + 1}`} title="Remove the assessment" onClick={() => onChange({ ...model, assessments: model.assessments.filter((_, k) => k !== i) })}>
                ✕
              </button>
            </div>
            <FieldError at={at} errors={errors} />
            <FieldError at={`${at}.kind`} errors={errors} />
            <div class="step-fields">
              <KeyInput
                at={`${at}.step`}
                spec={{ key: "step", label: "Judged on", kind: "select" }}
                value={a.step}
                options={["", ...steps.filter((s) => s !== "")]}
                emptyText="the whole run"
                errors={errors}
                disabled={disabled}
                onInput={(v) => setAssessment(i, { ...a, step: v })}
              />
              {field(ASSESSMENT_COMMON[2]!, { emptyText: "error" })}
              {ASSESSMENT_KEYS[a.kind].filter((spec) => shown(spec.key, a.fields, errors, at)).map((spec) =>
                field(spec, {
                  list: spec.kind === "signal" ? "trace-signals" : undefined,
                  emptyText: spec.key === "metric" ? "rms_pct" : undefined,
                }),
              )}
              <div class={`field window ${errors[`${at}.window_s`] ? "invalid" : ""}`} data-field={`${at}.window_s`}>
                <label for={fieldId(`${at}.window_s`)}>
                  Window <span class="unit">[s after the start]</span>
                </label>
                <span class="pair">
                  <input
                    id={fieldId(`${at}.window_s`)}
                    type="text"
                    inputMode="decimal"
                    placeholder="t0"
                    aria-label="window start"
                    value={a.fields.window_t0 ?? ""}
                    disabled={disabled}
                    aria-invalid={errors[`${at}.window_s`] ? true : undefined}
                    onInput={(e) => setF("window_t0", (e.target as HTMLInputElement).value)}
                  />
                  <input
                    type="text"
                    inputMode="decimal"
                    placeholder="t1"
                    aria-label="window end"
                    value={a.fields.window_t1 ?? ""}
                    disabled={disabled}
                    onInput={(e) => setF("window_t1", (e.target as HTMLInputElement).value)}
                  />
                </span>
                <span class="hint">empty: the whole step</span>
                <FieldError at={`${at}.window_s`} errors={errors} />
              </div>
              {b.bounds ? (
                <>
                  {limit === "" || a.fields.min || a.fields.max || errors[`${at}.min`] || errors[`${at}.max`] ? (
                    <>
                      {field({ key: "min", label: "Min", kind: "float", hint: a.kind === "reference" ? "% of the reference's range" : "in the measured unit" })}
                      {field({ key: "max", label: "Max", kind: "float", hint: a.kind === "reference" ? "% of the reference's range" : "in the measured unit" })}
                    </>
                  ) : null}
                  {b.limit ? (
                    <div class="limit-pick">
                      {field({ key: "limit", label: "Limit level (instead of min/max)", kind: "select" }, { options: ["", ...limitChoices()], emptyText: "none: min/max" })}
                      {limit ? (
                        <span class="resolved" data-testid={`limit-resolved-${i}`}>
                          {resolved ? `= ${resolved.value} ${resolved.unit} (${resolved.from})` : "level unknown here (the run's)"}
                        </span>
                      ) : null}
                    </div>
                  ) : null}
                </>
              ) : null}
            </div>
          </div>
        );
      })}
    </section>
  );
}

function PointsTable({ step, at, errors, disabled, onChange }: { step: StepModel; at: string; errors: Record<string, string>; disabled: boolean; onChange: (p: [string, string][]) => void }) {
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

interface KeyInputProps {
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

function KeyInput({ at, spec, value, errors, disabled, options, emptyText, list, onInput }: KeyInputProps) {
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

function shown(key: string, f: Record<string, string>, errors: Record<string, string>, at: string): boolean {
  const rule = ONLY_WITH[key];
  if (!rule || !("statistic" in f || "fault" in f || "expect" in f)) return true;
  return rule(f) || ((f[key] ?? "") !== "" && f[key] !== "false") || errors[`${at}.${key}`] !== undefined;
}

function FieldError({ at, errors }: { at: string; errors: Record<string, string> }) {
  const e = errors[at];
  return e ? (
    <span class="field-error block" role="alert" data-field-error={at}>
      {at}: {e}
    </span>
  ) : null;
}
