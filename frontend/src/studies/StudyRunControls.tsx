/**
 * Run, resume, run afresh or cancel a saved study (engineers; the server checks the role and
 * refuses, e.g. while a HILS run holds the bench: its 409 is shown here).
 */
import type { ProgressView } from "./studyProgress";
import { ACTIVE_STATES } from "./studyProgress";

interface Props {
  progress: ProgressView;
  dirty: boolean; // the form has unsaved changes (a run uses the saved document)
  busy: boolean;
  onRun: (fresh: boolean) => void;
  onCancel: () => void;
}

export function StudyRunControls({ progress, dirty, busy, onRun, onCancel }: Props) {
  const active = ACTIVE_STATES.has(progress.state);
  if (active) {
    return (
      <div class="buttons study-run">
        <button type="button" class="danger" disabled={busy || progress.state === "cancelling"} onClick={onCancel} data-testid="cancel-study">
          {progress.state === "cancelling" ? "Cancelling…" : "Cancel"}
        </button>
      </div>
    );
  }
  const partial = progress.done > 0 && progress.done < progress.total && progress.state !== "completed";
  const fresh = (why: string) => {
    if (progress.done > 0 && !window.confirm(`${why}: the ${progress.done} points done are discarded. Run the study afresh?`)) return;
    onRun(true);
  };
  return (
    <div class="buttons study-run">
      {partial ? (
        <>
          <button type="button" class="primary" disabled={busy || dirty} onClick={() => onRun(false)} data-testid="run-study">
            Resume ({progress.total - progress.done} points left)
          </button>
          <button type="button" disabled={busy || dirty} onClick={() => fresh("Run fresh")} data-testid="run-fresh">
            Run fresh
          </button>
        </>
      ) : progress.done > 0 ? (
        <button type="button" class="primary" disabled={busy || dirty} onClick={() => fresh("Run again")} data-testid="run-study">
          Run again
        </button>
      ) : (
        <button type="button" class="primary" disabled={busy || dirty} onClick={() => onRun(false)} data-testid="run-study">
          Run
        </button>
      )}
      {dirty ? <span class="hint">Save the changes first: a run uses the saved study.</span> : null}
    </div>
  );
}
