/**
 * Pick the parameter a row varies: a search box filtering a list grouped by table (the key
 * without its last part: "hydraulics.branches.p1_main_relief.relief"), each with its unit.
 */
import { useState } from "preact/hooks";
import type { StudyParameterInfo } from "../api/types";
import { fieldId } from "../components/Field";
import { unitText } from "../forms/bounds";
import { groupParameters } from "./studyForm";

interface Props {
  field: string; // "parameters[0].key"
  value: string;
  infos: readonly StudyParameterInfo[];
  taken: readonly string[]; // keys other rows vary
  error?: string | undefined;
  disabled?: boolean;
  onChange: (key: string) => void;
}

export function ParameterPicker({ field, value, infos, taken, error, disabled, onChange }: Props) {
  const [search, setSearch] = useState("");
  const id = fieldId(field);
  const groups = groupParameters(infos, search);
  const known = infos.some((p) => p.key === value);
  const shown = groups.some(([, list]) => list.some((p) => p.key === value));
  return (
    <div class={`field param-picker ${error ? "invalid" : ""}`} data-field={field}>
      <label for={id}>Parameter</label>
      <input
        type="search"
        class="param-search"
        placeholder="Search parameters…"
        aria-label="Search parameters"
        value={search}
        disabled={disabled}
        onInput={(e) => setSearch((e.target as HTMLInputElement).value)}
      />
      <select
        id={id}
        name={field}
        value={value}
        disabled={disabled}
        data-testid="param-key"
        aria-invalid={error ? true : undefined}
        aria-describedby={error ? `${id}-error` : undefined}
        onChange={(e) => onChange((e.target as HTMLSelectElement).value)}
      >
        <option value="">(choose)</option>
        {value && !shown ? (
          <option value={value}>
            {value}
            {known ? "" : " (not in this campaign)"}
          </option>
        ) : null}
        {groups.map(([table, list]) => (
          <optgroup key={table} label={table}>
            {list.map((p) => (
              <option key={p.key} value={p.key} disabled={p.key !== value && taken.includes(p.key)} title={p.description}>
                {p.key.slice(table === "(top level)" ? 0 : table.length + 1)}
                {unitText(p.unit) ? ` [${unitText(p.unit)}]` : ""}
              </option>
            ))}
          </optgroup>
        ))}
      </select>
      {error ? (
        <span class="field-error" id={`${id}-error`} role="alert" data-field-error={field}>
          {error}
        </span>
      ) : null}
    </div>
  );
}
