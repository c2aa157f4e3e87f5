/**
 * The campaign form's test sequence: the steps in playing order (add by kind, remove, move up
 * and down, each kind's keys with units, a speed profile's points as a table), the machine keys
 * set_parameter steps may write (`[sequence] settable`), and the assessments grouped under the
 * step they judge (or the whole run), a `limit` bound showing the level it resolves to from the
 * form's safety limits (the one limit spec). Every input is named by the server's field
 * (`steps[2].duration_s`, `assessments[0].max`), where its 422 message shows.
 */
import { useState } from "preact/hooks";
import {
  type AssessmentModel,
  PLANT_SIGNALS,
  STEP_KEYS,
  STEP_KINDS,
  STEP_KIND_TEXT,
  type StepKind,
  type StepModel,
  TRACE_SIGNALS,
  assessmentGroups,
  move,
  newStep,
  removeStep,
  renameStep,
} from "../forms/sequenceForm";
import { AssessmentGroup } from "./AssessmentGroup";
import { FieldError, KeyInput, PointsTable, type SequenceEditorProps, shown } from "./sequenceInputs";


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

export function SequenceEditor(props: SequenceEditorProps) {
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

function Settable({ model, onChange, errors, disabled, parameters }: SequenceEditorProps) {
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

