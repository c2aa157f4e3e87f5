/** Small pure helpers of the calibration pages (no DOM: the unit tests import them). */
import type { CalibrationSummary } from "./types";

/** Newest first (by creation time, then id). */
export function newestFirst(list: CalibrationSummary[]): CalibrationSummary[] {
  return [...list].sort((a, b) => b.created_at.localeCompare(a.created_at) || String(b.id).localeCompare(String(a.id), undefined, { numeric: true }));
}

/** The machine's name of the written file ("models/machines/x-cal.toml" or "x-cal" -> "x-cal"). */
export function machineNameOf(written: string): string {
  return written.split(/[\\/]/).at(-1)!.replace(/\.toml$/, "");
}
