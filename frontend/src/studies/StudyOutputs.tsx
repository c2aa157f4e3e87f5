/** What each point records: figures (checkboxes), the campaign's assessments, a decimated trace. */
import { StudyInput } from "./StudyInput";
import { FIGURES, type StudyForm } from "./studyForm";

interface Props {
  form: StudyForm;
  errors: Record<string, string>;
  disabled: boolean;
  onChange: (patch: Partial<StudyForm>) => void;
}

export function StudyOutputs({ form, errors, disabled, onChange }: Props) {
  const toggle = (name: string, on: boolean) =>
    onChange({ figures: on ? FIGURES.filter((f) => f === name || form.figures.includes(f)) : form.figures.filter((f) => f !== name) });
  return (
    <fieldset data-testid="study-outputs">
      <legend>Outputs of each point</legend>
      <div class={`field ${errors["outputs.figures"] ? "invalid" : ""}`} data-field="outputs.figures">
        <span>Figures</span>
        <div class="figure-checks inline-checks">
          {FIGURES.map((name) => (
            <label key={name}>
              <input
                type="checkbox"
                name="outputs.figures"
                value={name}
                checked={form.figures.includes(name)}
                disabled={disabled}
                data-testid={`figure-${name}`}
                onChange={(e) => toggle(name, (e.target as HTMLInputElement).checked)}
              />
              {name}
            </label>
          ))}
        </div>
        {errors["outputs.figures"] ? (
          <span class="field-error" role="alert" data-field-error="outputs.figures">
            {errors["outputs.figures"]}
          </span>
        ) : null}
      </div>
      <div class={`field check ${errors["outputs.assessments"] ? "invalid" : ""}`} data-field="outputs.assessments">
        <label>
          <input
            type="checkbox"
            name="outputs.assessments"
            checked={form.assessments}
            disabled={disabled}
            data-testid="study-assessments"
            onChange={(e) => onChange({ assessments: (e.target as HTMLInputElement).checked })}
          />
          the campaign's assessments (measured value and pass/fail per point)
        </label>
      </div>
      <div class="field-row">
        <StudyInput
          field="outputs.trace_signals"
          label="Trace signals"
          wide
          value={form.traceSignals}
          placeholder="e.g. motor_speed_rad_per_s, shaft_torque_Nm"
          note="comma separated; empty: no trace"
          onInput={(v) => onChange({ traceSignals: v })}
          error={errors["outputs.trace_signals"]}
          disabled={disabled}
          testId="study-trace-signals"
        />
        <StudyInput
          field="outputs.trace_every_s"
          label="Every"
          unit="s"
          value={form.traceEvery}
          onInput={(v) => onChange({ traceEvery: v })}
          error={errors["outputs.trace_every_s"]}
          disabled={disabled}
          testId="study-trace-every"
        />
        <StudyInput
          field="execution.points_per_task"
          label="Points per task"
          value={form.pointsPerTask}
          note="points one cluster task runs; 0: automatic (about 8 tasks per worker)"
          onInput={(v) => onChange({ pointsPerTask: v })}
          error={errors["execution.points_per_task"]}
          disabled={disabled}
          testId="study-points-per-task"
        />
      </div>
    </fieldset>
  );
}
