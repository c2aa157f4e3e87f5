/**
 * Reading a stored study document. The server's schema types it `{[key: string]: unknown}`
 * (schemas/studies.py: `document: dict[str, Any]`, checked by hils.studies.study_spec.parse_study
 * and stored as `Study.to_dict()`), so nothing here trusts a shape: each field is read with its
 * type checked, and a missing or odd one reads as absent (the form then shows it empty and the
 * server names it on save).
 */
import type { StudyDocumentBody } from "../api/types";

type Table = Record<string, unknown>;

const isTable = (v: unknown): v is Table => typeof v === "object" && v !== null && !Array.isArray(v);

/** `doc[name]` when it is a table, else an empty one. */
export function tableOf(doc: unknown, name: string): Table {
  const v = isTable(doc) ? doc[name] : undefined;
  return isTable(v) ? v : {};
}

export function textOf(t: Table, key: string): string | undefined {
  const v = t[key];
  return typeof v === "string" ? v : undefined;
}

export function numberOf(t: Table, key: string): number | undefined {
  const v = t[key];
  return typeof v === "number" && Number.isFinite(v) ? v : undefined;
}

export function boolOf(t: Table, key: string): boolean | undefined {
  const v = t[key];
  return typeof v === "boolean" ? v : undefined;
}

/** `t[key]` as a list of texts (other items left out; undefined when it is no list). */
export function textsOf(t: Table, key: string): string[] | undefined {
  const v = t[key];
  return Array.isArray(v) ? v.filter((x): x is string => typeof x === "string") : undefined;
}

/** `t[key]` as a list of numbers (undefined when it is no list). */
export function numbersOf(t: Table, key: string): number[] | undefined {
  const v = t[key];
  return Array.isArray(v) ? v.filter((x): x is number => typeof x === "number") : undefined;
}

/** The `[[parameters]]` tables of a document. */
export function parametersOf(doc: StudyDocumentBody): Table[] {
  const v = doc.parameters;
  return Array.isArray(v) ? v.filter(isTable) : [];
}

/** What the lists show of a document: its design, samples and varied keys. */
export function documentSummary(doc: StudyDocumentBody): { design: string; samples: number | undefined; keys: string[] } {
  const space = tableOf(doc, "space");
  return {
    design: textOf(space, "design") ?? "–",
    samples: numberOf(space, "samples"),
    keys: parametersOf(doc)
      .map((p) => textOf(p, "key"))
      .filter((k): k is string => !!k),
  };
}
