/**
 * One parameter of the study: which one (ParameterPicker), its unit and declared range, and
 * the inputs its design needs (min/max/levels/scale, a list of values, or a distribution).
 */
import type { StudyParameterInfo } from "../api/types";
import { unitText } from "../forms/bounds";
import { ParameterPicker } from "./ParameterPicker";
import { formatNumber } from "./resultColumns";
import { StudyInput } from "./StudyInput";
import { DISTRIBUTIONS, type ParamRow, type StudyDesign, type StudyDistribution, type StudyScale, declaredRange, paramField, rowFields } from "./studyForm";

interface Props {
  index: number;
  row: ParamRow;
  design: StudyDesign;
  infos: readonly StudyParameterInfo[];
  taken: readonly string[];
  errors: Record<string, string>;
  disabled: boolean;
  onChange: (row: ParamRow) => void;
  onRemove: () => void;
}

const LABELS: Record<string, string> = {
  min: "Min",
  max: "Max",
  levels: "Levels",
  mean: "Mean",
  std: "Std dev",
  median: "Median",
  sigma: "Sigma (log)",
  mode: "Mode",
  values: "Values",
};

export function ParameterRow({ index, row, design, infos, taken, errors, disabled, onChange, onRemove }: Props) {
  const info = infos.find((p) => p.key === row.key);
  const f = (name: string) => paramField(index, name);
  const fields = rowFields(design, row);
  const set = (patch: Partial<ParamRow>) => onChange({ ...row, ...patch });
  const unit = info ? unitText(info.unit) : "";
  const unitOf = (name: string) => (name === "levels" || name === "sigma" ? undefined : unit || undefined);
  return (
    <fieldset class="param-row" data-testid="param-row" data-key={row.key}>
      <legend class="sr-only">{`Parameter ${index + 1}${row.key ? `: ${row.key}` : ""}`}</legend>
      <div class="param-row-head">
        <ParameterPicker
          field={f("key")}
          value={row.key}
          infos={infos}
          taken={taken}
          error={errors[f("key")]}
          disabled={disabled}
          onChange={(key) => set({ key })}
        />
        <div class="param-info">
          {row.key ? <code class="param-full-key">{row.key}</code> : null}
          {info ? (
            <>
              {" "}
              <span class="unit" data-testid="param-unit">
                {unit ? `[${unit}]` : "[–]"}
              </span>{" "}
              <span class="field-bound" data-testid="param-range">
                {declaredRange(info)}
              </span>
              {info.description ? <div class="sub">{info.description}</div> : null}
            </>
          ) : null}
        </div>
        {!disabled ? (
          <button type="button" class="small danger" onClick={onRemove} aria-label={`Remove parameter ${index + 1}`}>
            Remove
          </button>
        ) : null}
      </div>
      <div class="param-row-fields">
        {design === "grid" ? (
          <label class="inline">
            <input type="checkbox" checked={row.useValues} disabled={disabled} onChange={(e) => set({ useValues: (e.target as HTMLInputElement).checked })} />
            list of values
          </label>
        ) : null}
        {fields.includes("distribution") ? (
          <StudyInput
            field={f("distribution")}
            label="Distribution"
            select
            value={row.distribution}
            onInput={(v) => set({ distribution: v as StudyDistribution })}
            error={errors[f("distribution")]}
            disabled={disabled}
          >
            {DISTRIBUTIONS.map((d) => (
              <option key={d} value={d}>
                {d}
              </option>
            ))}
          </StudyInput>
        ) : null}
        {fields
          .filter((n) => n !== "distribution" && n !== "scale")
          .map((n) => (
            <StudyInput
              key={n}
              field={f(n)}
              label={LABELS[n] ?? n}
              unit={unitOf(n)}
              value={String(row[n])}
              onInput={(v) => set({ [n]: v } as Partial<ParamRow>)}
              error={errors[f(n)]}
              disabled={disabled}
              wide={n === "values"}
              placeholder={n === "values" ? "e.g. 1e5, 2e5, 4e5" : info?.value != null && (n === "min" || n === "max") ? `campaign: ${formatNumber(info.value)}` : undefined}
              testId={n === "min" ? "param-min" : n === "max" ? "param-max" : n === "values" ? "param-values" : `param-${n}`}
            />
          ))}
        {fields.includes("scale") ? (
          <StudyInput
            field={f("scale")}
            label="Scale"
            select
            value={row.scale}
            onInput={(v) => set({ scale: v as StudyScale })}
            error={errors[f("scale")]}
            disabled={disabled}
            testId="param-scale"
          >
            <option value="linear">linear</option>
            <option value="log">log</option>
          </StudyInput>
        ) : null}
      </div>
    </fieldset>
  );
}
