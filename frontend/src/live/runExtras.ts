/**
 * What the console shows of the streaming run beside its samples, read from the run's record
 * (`GET /api/runs/{run_id}`, polled while it streams): the campaign's limits (the plots' limit
 * lines), a test's step table (the step bands and progress) and the notes written on it (by
 * this console or another operator's).
 */
import type { RunDetail, RunEventPublic } from "../api/types";
import { type StepInfo, stepTableOf } from "../plots/stepBands";

export interface LiveNote {
  t_s: number;
  text: string;
  user: string | null;
  kind: string;
}

export interface RunExtras {
  limits: Record<string, unknown> | null; // the run's campaign limits (null: not read yet)
  steps: StepInfo[]; // the test's step table (empty: not a test)
  notes: LiveNote[];
}

export function noteOf(e: RunEventPublic): LiveNote | null {
  return e.t_s == null ? null : { t_s: e.t_s, text: e.text, user: e.user, kind: e.kind };
}

/** `cur` with what the run's record adds (limits once, a changed step table, new notes), or
 * null when it adds nothing. */
export function mergeRunDetail(cur: RunExtras, detail: RunDetail, cycleDurationS: number | null): RunExtras | null {
  const limits = (detail.document as { limits?: Record<string, unknown> }).limits;
  const limitsChanged = cur.limits === null && limits !== undefined;
  const steps = stepTableOf(detail, cycleDurationS);
  const stepsChanged = steps.length !== cur.steps.length || steps.some((x, i) => x.nominal_s !== cur.steps[i]?.nominal_s);
  const seen = new Set(cur.notes.map((n) => `${n.t_s}|${n.text}`));
  const fresh = detail.events
    .filter((e) => e.kind === "note" && !seen.has(`${e.t_s}|${e.text}`))
    .map(noteOf)
    .filter((n): n is LiveNote => n !== null);
  if (!fresh.length && !limitsChanged && !stepsChanged) return null;
  return {
    limits: limitsChanged ? (limits ?? null) : cur.limits,
    steps: stepsChanged ? steps : cur.steps,
    notes: fresh.length ? [...cur.notes, ...fresh] : cur.notes,
  };
}

export const NOTES_POLL_MS = 4000; // notes written by others show up within this [ms]

/** What the poller needs of the store: the run that streams and its extras now. */
export interface ExtrasHost {
  readonly run: { run_id: string; cycle_duration_s?: number | null } | null;
  readonly limits: RunExtras["limits"];
  readonly steps: RunExtras["steps"];
  readonly notes: RunExtras["notes"];
}

/**
 * Reads the streaming run's record at once and every NOTES_POLL_MS while that run streams,
 * and hands what it adds to `apply`; stops by itself when no run streams.
 */
export class RunExtrasPoller {
  private timer: ReturnType<typeof setInterval> | null = null;

  constructor(
    private readonly getDetail: ((runId: string) => Promise<RunDetail>) | null,
    private readonly host: ExtrasHost,
    private readonly apply: (extras: RunExtras) => void,
  ) {}

  follow(runId: string): void {
    this.stop();
    if (!this.getDetail) return; // no API client (tests): nothing to read
    void this.load(runId);
    this.timer = setInterval(() => {
      if (this.host.run) void this.load(this.host.run.run_id);
      else this.stop();
    }, NOTES_POLL_MS);
  }

  stop(): void {
    if (this.timer) clearInterval(this.timer);
    this.timer = null;
  }

  private async load(runId: string): Promise<void> {
    if (!this.getDetail) return;
    try {
      const detail = await this.getDetail(runId);
      const run = this.host.run;
      if (run?.run_id !== runId) return;
      const merged = mergeRunDetail(this.host, detail, run.cycle_duration_s ?? null);
      if (merged) this.apply(merged);
    } catch {
      /* limits lines are optional; errors surface elsewhere */
    }
  }
}
