/** A study's state, progress bar and counts (done/total, rate, time left, failures, workers). */
import { type ProgressView, percent, pointsText, progressDetail } from "./studyProgress";

export function StudyStateBadge({ state }: { state: string }) {
  return <span class={`state study-state ${state}`} data-state={state}>{state}</span>;
}

export function StudyProgressBar({ p, detail = true, testId = "study-progress" }: { p: ProgressView; detail?: boolean; testId?: string }) {
  return (
    <div class="study-progress" data-testid={testId} data-done={p.done} data-total={p.total}>
      <span
        class="progress"
        role="progressbar"
        aria-valuemin={0}
        aria-valuemax={p.total}
        aria-valuenow={p.done}
        aria-label={pointsText(p)}
      >
        <span style={{ width: `${percent(p)}%` }} />
      </span>
      <span class="study-progress-text">{detail ? progressDetail(p) : pointsText(p)}</span>
    </div>
  );
}
