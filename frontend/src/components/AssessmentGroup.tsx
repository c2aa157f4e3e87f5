/**
 * The assessments of one step (or of the whole run) in the sequence editor: each with its
 * kind's keys, a window, and its bound (min/max, or a limit level shown with the value it
 * resolves to from the form's safety limits: the one limit spec), and an "Add assessment".
 */
import { useState } from "preact/hooks";
import {
  ASSESSMENT_COMMON,
  ASSESSMENT_KEYS,
  ASSESSMENT_KINDS,
  type AssessmentKind,
  type AssessmentModel,
  BOUNDED,
  type KeySpec,
  type assessmentGroups,
  limitChoices,
  newAssessment,
  resolveLimit,
} from "../forms/sequenceForm";
import { fieldId } from "./Field";
import { FieldError, KeyInput, type KeyInputProps, type SequenceEditorProps, shown } from "./sequenceInputs";

interface GroupProps extends SequenceEditorProps {
  group: ReturnType<typeof assessmentGroups>[number];
  setAssessment: (i: number, a: AssessmentModel) => void;
}

export function AssessmentGroup({ group, model, onChange, errors, disabled, setAssessment, limitValues, limitDefaults }: GroupProps) {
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

