/**
 * One labelled input of the study form named after its dotted document field, with a note
 * beside it (unit, declared range) and its error below it (Field.tsx's classes and
 * `data-field-error`, so the page's error summary and focus work the same).
 */
import type { ComponentChildren } from "preact";
import { fieldId } from "../components/Field";

interface Props {
  field: string; // the dotted document field ("parameters[0].min")
  label: string;
  value: string;
  onInput: (v: string) => void;
  error?: string | undefined;
  note?: string | undefined;
  unit?: string | undefined;
  disabled?: boolean;
  testId?: string;
  select?: boolean; // children are the <option>s
  wide?: boolean;
  placeholder?: string;
  children?: ComponentChildren;
}

export function StudyInput(p: Props) {
  const id = fieldId(p.field);
  const errId = `${id}-error`;
  const noteId = `${id}-note`;
  const describedBy = [p.note ? noteId : "", p.error ? errId : ""].filter(Boolean).join(" ") || undefined;
  const common = {
    id,
    name: p.field,
    disabled: p.disabled,
    "aria-invalid": p.error ? true : undefined,
    "aria-describedby": describedBy,
    "data-testid": p.testId,
  };
  return (
    <div class={`field ${p.wide ? "wide" : ""} ${p.error ? "invalid" : ""}`} data-field={p.field}>
      <label for={id}>
        {p.label}
        {p.unit ? <span class="unit"> [{p.unit}]</span> : null}
      </label>
      {p.select ? (
        <select {...common} value={p.value} onChange={(e) => p.onInput((e.target as HTMLSelectElement).value)}>
          {p.children}
        </select>
      ) : (
        <input
          {...common}
          type="text"
          value={p.value}
          placeholder={p.placeholder}
          onInput={(e) => p.onInput((e.target as HTMLInputElement).value)}
        />
      )}
      {p.note ? (
        <span class="field-bound" id={noteId}>
          {p.note}
        </span>
      ) : null}
      {p.error ? (
        <span class="field-error" id={errId} role="alert" data-field-error={p.field}>
          {p.error}
        </span>
      ) : null}
    </div>
  );
}
