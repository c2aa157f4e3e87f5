/**
 * The bench queue: its state and why (running, paused, idle), the progress, and the items of
 * the current pass with their runs and verdicts (GET /api/queue, fetched again whenever the
 * live `queue` changes). Operators add an item (a campaign, repetitions, continue on a trip,
 * the mode), remove or move a queued one, start and pause the queue; everyone else who may see
 * runs sees it read-only. The server enforces the roles; its refusals are shown as they come.
 */
import { useEffect, useState } from "preact/hooks";
import type { CampaignPublic, QueueItemPublic, QueuePublic } from "../api/types";
import { ErrorText } from "../components/ErrorText";
import type { LiveStore } from "../live/store";
import { useObservable } from "../observable";
import { onLinkClick } from "../router";
import type { Session } from "../session";
import { VerdictBadge } from "../results/TestResult";
import { liveQueueKey } from "./queueKey";
import "../results/results.css";

function when(iso: string | null | undefined): string {
  return iso ? new Date(iso).toLocaleString() : "–";
}

export function QueueTabs({ here }: { here: "queue" | "summary" }) {
  return (
    <span class="tabs-inline">
      <a href="/queue" onClick={onLinkClick} aria-current={here === "queue" ? "page" : undefined}>
        Queue
      </a>
      ·
      <a href="/queue/summary" onClick={onLinkClick} aria-current={here === "summary" ? "page" : undefined} data-testid="summary-link">
        Morning summary
      </a>
    </span>
  );
}

export function QueuePage({ session, store }: { session: Session; store: LiveStore }) {
  useObservable(store);
  const api = session.api;
  const canOperate = session.can("operator");
  const [queue, setQueue] = useState<QueuePublic | null>(null);
  const [error, setError] = useState<unknown>(null);
  const [actionError, setActionError] = useState<unknown>(null);
  const [tick, setTick] = useState(0);
  const key = liveQueueKey(store);

  useEffect(() => {
    let stop = false;
    api
      .get("/api/queue")
      .then((q) => {
        if (stop) return;
        setQueue(q);
        setError(null);
      })
      .catch((e) => !stop && setError(e));
    return () => {
      stop = true;
    };
  }, [key, tick]);

  const act = async (fn: () => Promise<unknown>) => {
    setActionError(null);
    try {
      await fn();
    } catch (e) {
      setActionError(e);
    }
    setTick((n) => n + 1);
  };

  const queued = (queue?.items ?? []).filter((i) => i.state === "queued").sort((a, b) => a.position - b.position);
  const p = queue?.progress;
  return (
    <main class="page" aria-labelledby="queue-title">
      <div class="page-head">
        <h1 id="queue-title">Bench queue</h1>
        <QueueTabs here="queue" />
      </div>
      <ErrorText error={error} />
      {queue ? (
        <div class="queue-state" data-testid="queue-state" data-state={queue.state}>
          <span class={`state ${queue.state}`}>{queue.state}</span>
          <span>
            {[
              queue.reason || (queue.state === "running" ? "runs the queued items one after another" : "nothing running"),
              queue.changed_by ? `by ${queue.changed_by}` : "",
              `since ${when(queue.changed_at)}`,
            ]
              .filter(Boolean)
              .join(" · ")}
          </span>
          {p?.text ? (
            <span data-testid="queue-progress">
              <b>{p.text}</b>
              {p.campaign_name ? ` · ${p.campaign_name}` : ""}
              {p.run_id ? (
                <>
                  {" · run "}
                  <a href={`/runs/${encodeURIComponent(p.run_id)}`} onClick={onLinkClick}>
                    {p.run_id}
                  </a>
                </>
              ) : null}
            </span>
          ) : null}
          <span class="sub" data-testid="queue-counts">
            {p ? `${p.counts.queued} queued · ${p.counts.running} running · ${p.counts.done} done · ${p.counts.stopped} stopped` : ""}
          </span>
          <span class="spacer" />
          {canOperate ? (
            <div class="actions">
              <button
                type="button"
                class="primary"
                disabled={queue.state === "running" || queued.length === 0}
                onClick={() => void act(() => api.post("/api/queue/start"))}
                data-testid="queue-start"
              >
                Start
              </button>
              <button type="button" disabled={queue.state !== "running"} onClick={() => void act(() => api.post("/api/queue/pause"))} data-testid="queue-pause">
                Pause
              </button>
            </div>
          ) : (
            <span class="sub">read-only: an operator runs the queue</span>
          )}
        </div>
      ) : error ? null : (
        <p>Loading…</p>
      )}
      <ErrorText error={actionError} />
      {canOperate ? <AddItem session={session} onAdded={() => setTick((n) => n + 1)} /> : null}
      {queue ? (
        queue.items.length === 0 ? (
          <p class="empty" data-testid="queue-empty">
            Nothing queued in this pass.
          </p>
        ) : (
          <ItemsTable
            items={queue.items}
            queued={queued}
            canOperate={canOperate}
            onRemove={(it) => void act(() => api.delete("/api/queue/items/{item_id}", { path: { item_id: it.id } }))}
            onMove={(it, position) => void act(() => api.post("/api/queue/items/{item_id}/move", { path: { item_id: it.id }, body: { position } }))}
          />
        )
      ) : null}
    </main>
  );
}

function ItemsTable({
  items,
  queued,
  canOperate,
  onRemove,
  onMove,
}: {
  items: QueueItemPublic[];
  queued: QueueItemPublic[];
  canOperate: boolean;
  onRemove: (it: QueueItemPublic) => void;
  onMove: (it: QueueItemPublic, position: number) => void;
}) {
  return (
    <table class="list" data-testid="queue-items">
      <thead>
        <tr>
          <th scope="col">#</th>
          <th scope="col">Campaign</th>
          <th scope="col">Mode</th>
          <th scope="col">Repetitions</th>
          <th scope="col">On a trip</th>
          <th scope="col">State</th>
          <th scope="col">Runs and verdicts</th>
          <th scope="col">Queued</th>
          {canOperate ? <th scope="col">Actions</th> : null}
        </tr>
      </thead>
      <tbody>
        {items.map((it, i) => {
          const qi = queued.findIndex((q) => q.id === it.id);
          return (
            <tr key={it.id} class={it.state === "running" ? "item-running" : ""} data-item={it.id} data-state={it.state}>
              <td class="num">{i + 1}</td>
              <td>
                {it.campaign_id != null ? (
                  <a href={`/campaigns/${it.campaign_id}/history`} onClick={onLinkClick}>
                    {it.campaign_name}
                  </a>
                ) : (
                  it.campaign_name
                )}
              </td>
              <td>{it.mode}</td>
              <td class="num">
                {it.run_ids.length} / {it.repetitions}
              </td>
              <td>{it.continue_on_trip ? "acknowledge, go on" : "pause the queue"}</td>
              <td>
                <span class={`item-state ${it.state}`}>{it.state}</span>
                {it.note ? <div class="sub">{it.note}</div> : null}
              </td>
              <td>
                <span class="run-links">
                  {it.run_ids.map((r, k) => (
                    <span key={r}>
                      <a href={`/runs/${encodeURIComponent(r)}`} onClick={onLinkClick}>
                        {r}
                      </a>{" "}
                      <VerdictBadge verdict={it.verdicts[k]} small />
                    </span>
                  ))}
                  {it.run_ids.length === 0 ? "–" : null}
                </span>
              </td>
              <td>
                {when(it.queued_at)}
                <div class="sub">by {it.queued_by ?? "–"}</div>
              </td>
              {canOperate ? (
                <td>
                  {qi >= 0 ? (
                    <div class="actions">
                      <button type="button" class="small" disabled={qi === 0} onClick={() => onMove(it, qi)} aria-label={`Move ${it.campaign_name} up`}>
                        ↑
                      </button>
                      <button type="button" class="small" disabled={qi === queued.length - 1} onClick={() => onMove(it, qi + 2)} aria-label={`Move ${it.campaign_name} down`}>
                        ↓
                      </button>
                      <button type="button" class="small danger" onClick={() => onRemove(it)} data-testid="queue-remove">
                        Remove
                      </button>
                    </div>
                  ) : null}
                </td>
              ) : null}
            </tr>
          );
        })}
      </tbody>
    </table>
  );
}

function AddItem({ session, onAdded }: { session: Session; onAdded: () => void }) {
  const api = session.api;
  const [campaigns, setCampaigns] = useState<CampaignPublic[]>([]);
  const [campaignId, setCampaignId] = useState("");
  const [repetitions, setRepetitions] = useState("1");
  const [continueOnTrip, setContinueOnTrip] = useState(false);
  const [mode, setMode] = useState("");
  const [error, setError] = useState<unknown>(null);
  const [busy, setBusy] = useState(false);
  useEffect(() => {
    api
      .get("/api/campaigns", { query: { limit: 500 } })
      .then((c) => {
        setCampaigns(c);
        const first = c[0];
        if (first && !campaignId) setCampaignId(String(first.id));
      })
      .catch(setError);
  }, []);
  const add = async (ev: Event) => {
    ev.preventDefault();
    setBusy(true);
    setError(null);
    try {
      await api.post("/api/queue/items", {
        body: {
          campaign_id: Number(campaignId),
          repetitions: Number(repetitions),
          continue_on_trip: continueOnTrip,
          mode: (mode || null) as "hils" | "simulation" | null,
        },
      });
      onAdded();
    } catch (e) {
      setError(e);
    } finally {
      setBusy(false);
    }
  };
  return (
    <form class="queue-add" onSubmit={(e) => void add(e)} aria-label="Add to the queue" data-testid="queue-add">
      <label>
        Campaign
        <select value={campaignId} onChange={(e) => setCampaignId((e.target as HTMLSelectElement).value)} data-testid="queue-campaign">
          {campaigns.map((c) => (
            <option key={c.id} value={c.id}>
              {c.name} ({c.mode})
            </option>
          ))}
        </select>
      </label>
      <label>
        Repetitions
        <input type="number" min={1} max={1000} step={1} value={repetitions} onInput={(e) => setRepetitions((e.target as HTMLInputElement).value)} data-testid="queue-repetitions" />
      </label>
      <label>
        Mode
        <select value={mode} onChange={(e) => setMode((e.target as HTMLSelectElement).value)} data-testid="queue-mode">
          <option value="">the campaign's</option>
          <option value="simulation">simulation</option>
          <option value="hils">hils</option>
        </select>
      </label>
      <label class="check">
        <input type="checkbox" checked={continueOnTrip} onChange={(e) => setContinueOnTrip((e.target as HTMLInputElement).checked)} /> continue after a trip
        (acknowledged automatically)
      </label>
      <button type="submit" class="primary" disabled={busy || !campaignId} data-testid="queue-add-button">
        Add to the queue
      </button>
      <ErrorText error={error} />
    </form>
  );
}
