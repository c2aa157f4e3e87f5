/** An operator note on the run's timeline (stored as an event, shown on the plots). */
import { useState } from "preact/hooks";
import type { ApiClient } from "../api/client";
import type { RunEventPublic } from "../api/types";
import { ErrorText } from "./ErrorText";

interface Props {
  api: ApiClient;
  runId: string;
  tS?: number | null; // unset: the live run's current time
  onAdded: (ev: RunEventPublic) => void;
}

export function NoteBox({ api, runId, tS, onAdded }: Props) {
  const [text, setText] = useState("");
  const [error, setError] = useState<unknown>(null);
  const [busy, setBusy] = useState(false);
  const submit = async (ev: Event) => {
    ev.preventDefault();
    if (!text.trim()) return;
    setBusy(true);
    setError(null);
    try {
      const body = tS != null ? { text: text.trim(), t_s: tS } : { text: text.trim() };
      const note = await api.post("/api/runs/{run_id}/notes", { path: { run_id: runId }, body });
      onAdded(note);
      setText("");
    } catch (e) {
      setError(e);
    } finally {
      setBusy(false);
    }
  };
  return (
    <form class="note-box" onSubmit={submit} data-testid="note-form">
      <label class="field">
        <span>Note{tS != null ? ` at t = ${tS.toFixed(2)} s` : " (at the run's current time)"}</span>
        <input
          value={text}
          maxLength={4000}
          onInput={(e) => setText((e.target as HTMLInputElement).value)}
          placeholder="what you saw…"
          name="note"
        />
      </label>
      <button type="submit" disabled={busy || !text.trim()}>
        Add note
      </button>
      <ErrorText error={error} />
    </form>
  );
}
