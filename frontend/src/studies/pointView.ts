/**
 * One point as GET /api/studies/{id}/points/{index} answers it (StudyPointPublic): its values,
 * figures and assessments are `dict[str, Any]` in the server's schema, so they are read here
 * with their types checked (a figure the run did not give is null; an assessment is
 * `{"measured": number | null, "result": "pass" | "fail" | ...}`, hils.studies.point_run).
 */
import type { StudyPoint } from "../api/types";

const finite = (v: unknown): number | null => (typeof v === "number" && Number.isFinite(v) ? v : null);

/** `[key, number | null]` of a point's `values` or `figures`, in the server's order. */
export function pointNumbers(values: StudyPoint["values"]): [string, number | null][] {
  return Object.entries(values).map(([k, v]) => [k, finite(v)]);
}

export interface PointAssessment {
  id: string;
  measured: number | null;
  result: string;
}

export function pointAssessments(assessments: StudyPoint["assessments"]): PointAssessment[] {
  return Object.entries(assessments).map(([id, a]) => {
    const t = typeof a === "object" && a !== null ? (a as Record<string, unknown>) : {};
    return { id, measured: finite(t.measured), result: typeof t.result === "string" ? t.result : "–" };
  });
}

/** The point's trace: its time axis [s] and each signal (null where not finite); null: none. */
export function pointTrace(trace: StudyPoint["trace"]): { time: number[]; signals: [string, (number | null)[]][] } | null {
  const t = trace?.time_s;
  if (!trace || !t?.length) return null;
  const time = t.map((x) => x ?? Number.NaN);
  const signals = Object.entries(trace).filter(([k]) => k !== "time_s");
  return signals.length ? { time, signals } : null;
}
