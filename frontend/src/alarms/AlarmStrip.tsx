/**
 * The alarm latch on every console page: "N alarms latched" with the newest texts (the live
 * `alarm_latch`, the same for every viewer), a link to the alarms page, and for operators an
 * Acknowledge with an optional note (POST /api/alarms/acknowledge: every active alarm). The
 * server enforces the role; a 409 (someone else was quicker) or 403 is said in words. The strip
 * goes when the server says nothing is latched.
 */
import { useState } from "preact/hooks";
import type { ApiClient } from "../api/client";
import { ApiError } from "../api/errors";
import type { LiveStore } from "../live/store";
import { useObservable } from "../observable";
import { onLinkClick } from "../router";
import "../results/results.css";

export function ackErrorText(e: unknown): string {
  if (e instanceof ApiError && e.status === 409) return `already acknowledged: ${e.message}`;
  if (e instanceof ApiError && e.status === 403) return `not allowed: ${e.message}`;
  return e instanceof Error ? e.message : String(e);
}

export function AlarmStrip({ store, api, canAck }: { store: LiveStore; api: ApiClient; canAck: boolean }) {
  useObservable(store);
  const [note, setNote] = useState("");
  const [busy, setBusy] = useState(false);
  const [error, setError] = useState("");
  const active = store.alarmLatch.active ?? 0;
  const latest = store.alarmLatch.latest ?? [];
  if (active <= 0) return null;
  const ack = async () => {
    setBusy(true);
    setError("");
    try {
      await api.post("/api/alarms/acknowledge", { body: { note } });
      setNote("");
    } catch (e) {
      setError(ackErrorText(e));
    } finally {
      setBusy(false);
    }
  };
  return (
    <section class="alarm-strip" role="status" aria-label="Latched alarms" data-testid="alarm-strip">
      <strong data-testid="alarm-count">
        {active} alarm{active === 1 ? "" : "s"} latched
      </strong>
      <ul>
        {latest.map((a) => (
          <li key={a.id} title={a.text} class={a.cleared ? "cleared" : ""}>
            {a.text}
            {a.count > 1 ? ` ×${a.count}` : ""} · run {a.run_id}
            {a.t_s != null ? ` t = ${a.t_s.toFixed(2)} s` : ""}
            {a.cleared ? " (back within limits)" : ""}
          </li>
        ))}
      </ul>
      <a href="/alarms" onClick={onLinkClick}>
        All alarms
      </a>
      {canAck ? (
        <div class="actions">
          <input
            type="text"
            value={note}
            maxLength={1000}
            placeholder="note (optional)"
            aria-label="Acknowledgement note"
            onInput={(e) => setNote((e.target as HTMLInputElement).value)}
          />
          <button type="button" class="small" disabled={busy} onClick={() => void ack()} data-testid="ack-alarms">
            Acknowledge {active === 1 ? "" : "all"}
          </button>
        </div>
      ) : (
        <span class="sub">an operator acknowledges them</span>
      )}
      {error ? <span class="error" role="alert">{error}</span> : null}
    </section>
  );
}
