/** The parameter rows of a new calibration: a declared parameter, its unit and description, min, max, initial. */
import { TextField } from "../components/TextField";
import { prettyUnit } from "../plots/tracePlots";
import { type ParameterRow, parameterRowOf } from "./calibrationForm";
import type { CalibrationParameter } from "./types";

interface Props {
  rows: ParameterRow[];
  infos: CalibrationParameter[];
  errors: Record<string, string>;
  disabled: boolean;
  onChange: (rows: ParameterRow[]) => void;
}

export function CalibrationParameters({ rows, infos, errors, disabled, onChange }: Props) {
  const used = new Set(rows.map((r) => r.key));
  const free = infos.filter((i) => !used.has(i.key));
  const set = (i: number, patch: Partial<ParameterRow>) => onChange(rows.map((r, j) => (j === i ? { ...r, ...patch } : r)));
  return (
    <fieldset class="calibration-parameters">
      <legend>Parameters to fit</legend>
      {rows.map((r, i) => {
        const info = infos.find((x) => x.key === r.key);
        const p = `parameters[${i}]`;
        return (
          <div class="mapping-row" key={i} data-testid="cal-param-row">
            <TextField
              name={`${p}.key`}
              label="Parameter"
              type="select"
              value={r.key}
              error={errors[`${p}.key`]}
              disabled={disabled}
              onInput={(v) => {
                const next = infos.find((x) => x.key === v);
                set(i, next ? parameterRowOf(next) : { key: v });
              }}
            >
              {[r.key, ...free.map((f) => f.key)].filter(Boolean).map((k) => (
                <option key={k} value={k}>
                  {k}
                </option>
              ))}
            </TextField>
            <span class="unit" data-testid="cal-param-unit">
              [{prettyUnit(info?.unit ?? "")}]
            </span>
            <TextField name={`${p}.min`} label="Min" value={r.min} error={errors[`${p}.min`]} disabled={disabled} onInput={(v) => set(i, { min: v })} />
            <TextField name={`${p}.max`} label="Max" value={r.max} error={errors[`${p}.max`]} disabled={disabled} onInput={(v) => set(i, { max: v })} />
            <TextField name={`${p}.initial`} label="Initial" value={r.initial} error={errors[`${p}.initial`]} disabled={disabled} onInput={(v) => set(i, { initial: v })} />
            <button type="button" class="small" disabled={disabled} onClick={() => onChange(rows.filter((_, j) => j !== i))}>
              Remove
            </button>
            {info ? <span class="hint param-description">{info.description}{info.value !== undefined ? ` (machine file: ${info.value})` : ""}</span> : null}
          </div>
        );
      })}
      <button type="button" class="small" data-testid="cal-add-param" disabled={disabled || !free.length} onClick={() => onChange([...rows, parameterRowOf(free[0]!)])}>
        Add a parameter
      </button>
      {!infos.length ? <p class="hint">The machine's calibratable parameters load when a machine is chosen.</p> : null}
    </fieldset>
  );
}
