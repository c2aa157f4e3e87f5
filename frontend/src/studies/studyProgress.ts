/**
 * A study's progress as the page shows it: the live store's entry when the server sends one
 * (every viewer at once), else the study's own `progress` (GET /api/studies/{id}, polled).
 */
import type { StudyPublic } from "../api/types";
import type { LiveStudy } from "../live/messages";

export interface ProgressView {
  state: string;
  total: number;
  done: number;
  failed: number;
  ratePerMin: number | null;
  etaS: number | null;
  workers: number | null;
}

export const ACTIVE_STATES = new Set(["running", "cancelling"]);

export function progressOf(study: Pick<StudyPublic, "state" | "points" | "progress">, live: LiveStudy | null): ProgressView {
  if (live) {
    return {
      state: live.state,
      total: live.total,
      done: live.done,
      failed: live.failed,
      ratePerMin: live.rate_per_min,
      etaS: live.eta_s,
      workers: live.workers,
    };
  }
  const p = study.progress;
  return {
    state: study.state,
    total: p?.total ?? study.points,
    done: p?.done ?? 0,
    failed: p?.failed ?? 0,
    ratePerMin: p?.rate_per_min ?? null,
    etaS: p?.eta_s ?? null,
    workers: p?.workers ?? null,
  };
}

/** "12 / 32 points" */
export const pointsText = (p: Pick<ProgressView, "done" | "total">) => `${p.done} / ${p.total} points`;

/** 0..100 [%] */
export const percent = (p: Pick<ProgressView, "done" | "total">) => (p.total > 0 ? Math.min(100, (100 * p.done) / p.total) : 0);

/** "1 h 02 min", "3 min 05 s", "42 s" */
export function durationText(s: number | null): string {
  if (s === null || !Number.isFinite(s) || s < 0) return "–";
  const t = Math.round(s);
  if (t >= 3600) return `${Math.floor(t / 3600)} h ${String(Math.floor((t % 3600) / 60)).padStart(2, "0")} min`;
  if (t >= 60) return `${Math.floor(t / 60)} min ${String(t % 60).padStart(2, "0")} s`;
  return `${t} s`;
}

/** "12 / 32 points · 4.2 points/min · 5 min 02 s left · 1 failed · 4 workers" */
export function progressDetail(p: ProgressView): string {
  return [
    pointsText(p),
    p.ratePerMin !== null ? `${p.ratePerMin.toFixed(1)} points/min` : "",
    ACTIVE_STATES.has(p.state) && p.etaS !== null ? `${durationText(p.etaS)} left` : "",
    p.failed ? `${p.failed} failed` : "",
    p.workers !== null && ACTIVE_STATES.has(p.state) ? `${p.workers} worker${p.workers === 1 ? "" : "s"}` : "",
  ]
    .filter(Boolean)
    .join(" · ");
}
