/**
 * Alarms: every alarm latched on the server, newest raise first (GET /api/alarms?state=all or
 * only the active ones), with who acknowledged it when and the note; operators acknowledge one
 * alarm (POST /api/alarms/{id}/acknowledge) or all. Refetched when the live latch changes.
 */
import { useEffect, useState } from "preact/hooks";
import type { AlarmPublic } from "../api/types";
import { ErrorText } from "../components/ErrorText";
import type { LiveStore } from "../live/store";
import { useObservable } from "../observable";
import { onLinkClick } from "../router";
import type { Session } from "../session";
import { ackErrorText } from "./AlarmStrip";
import "../results/results.css";

function when(iso: string | null | undefined): string {
  return iso ? new Date(iso).toLocaleString() : "–";
}

export function AlarmsPage({ session, store }: { session: Session; store: LiveStore }) {
  useObservable(store);
  const api = session.api;
  const [which, setWhich] = useState<"all" | "active">("all");
  const [rows, setRows] = useState<AlarmPublic[] | null>(null);
  const [error, setError] = useState<unknown>(null);
  const [ackError, setAckError] = useState("");
  const [tick, setTick] = useState(0);
  const canAck = session.can("operator");
  const latchKey = `${store.alarmLatch.active}:${(store.alarmLatch.latest ?? []).map((a) => `${a.id}.${a.count}`).join(",")}`;

  useEffect(() => {
    let stop = false;
    api
      .get("/api/alarms", { query: { state: which, limit: 500 } })
      .then((r) => {
        if (stop) return;
        setRows(r);
        setError(null);
      })
      .catch((e) => !stop && setError(e));
    return () => {
      stop = true;
    };
  }, [which, latchKey, tick]);

  const ack = async (id: number) => {
    setAckError("");
    try {
      await api.post("/api/alarms/{alarm_id}/acknowledge", { path: { alarm_id: id }, body: { note: "" } });
    } catch (e) {
      setAckError(ackErrorText(e));
    }
    setTick((n) => n + 1);
  };

  return (
    <main class="page" aria-labelledby="alarms-title">
      <div class="page-head">
        <h1 id="alarms-title">Alarms</h1>
        <span class="sub">
          {store.alarmLatch.active} latched (not acknowledged) · warnings of HILS runs, kept until an operator acknowledges them
        </span>
        <label class="inline">
          Show{" "}
          <select value={which} onChange={(e) => setWhich((e.target as HTMLSelectElement).value as "all" | "active")} data-testid="alarm-filter">
            <option value="all">all</option>
            <option value="active">latched only</option>
          </select>
        </label>
      </div>
      <ErrorText error={error} />
      {ackError ? (
        <p class="error" role="alert">
          {ackError}
        </p>
      ) : null}
      {rows === null ? (
        <p>Loading…</p>
      ) : rows.length === 0 ? (
        <p class="empty" data-testid="no-alarms">
          {which === "all" ? "No alarms recorded." : "Nothing latched."}
        </p>
      ) : (
        <table class="list" data-testid="alarm-list">
          <thead>
            <tr>
              <th scope="col">Alarm</th>
              <th scope="col">Run</th>
              <th scope="col">Limit</th>
              <th scope="col">Raised</th>
              <th scope="col" class="num">Count</th>
              <th scope="col">Cleared</th>
              <th scope="col">Acknowledged</th>
            </tr>
          </thead>
          <tbody>
            {rows.map((a) => (
              <tr key={a.id} class={a.acknowledged_at ? "" : "latched"} data-alarm={a.id}>
                <td>
                  {a.text}
                  {a.t_s != null ? <div class="sub">t = {a.t_s.toFixed(3)} s</div> : null}
                </td>
                <td class="nowrap">
                  <a href={`/runs/${encodeURIComponent(a.run_id)}`} onClick={onLinkClick}>
                    {a.run_id}
                  </a>
                </td>
                <td>{a.limit_name}</td>
                <td>
                  {when(a.raised_at)}
                  {a.last_raised_at !== a.raised_at ? <div class="sub">newest {when(a.last_raised_at)}</div> : null}
                </td>
                <td class="num">{a.count}</td>
                <td>{a.cleared_at ? when(a.cleared_at) : "–"}</td>
                <td data-testid="acked">
                  {a.acknowledged_at ? (
                    <>
                      by {a.acknowledged_by ?? "–"}
                      <div class="sub">
                        {when(a.acknowledged_at)}
                        {a.note ? ` · ${a.note}` : ""}
                      </div>
                    </>
                  ) : canAck ? (
                    <button type="button" class="small" onClick={() => void ack(a.id)}>
                      Acknowledge
                    </button>
                  ) : (
                    <span class="result r-warn">latched</span>
                  )}
                </td>
              </tr>
            ))}
          </tbody>
        </table>
      )}
    </main>
  );
}
