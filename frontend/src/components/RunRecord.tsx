/** A run's record: settings frozen at start, statistics, events and trips. */
import { Fragment } from "preact";
import type { RunDetail } from "../api/types";

type Hist = { p50_us?: number; p99_us?: number; max_us?: number };

function histRow(name: string, h: unknown) {
  const x = (h ?? {}) as Hist;
  const f = (v: number | undefined) => (v == null ? "–" : `${v.toFixed(0)} µs`);
  return (
    <tr key={name}>
      <th scope="row">{name}</th>
      <td>{f(x.p50_us)}</td>
      <td>{f(x.p99_us)}</td>
      <td>{f(x.max_us)}</td>
    </tr>
  );
}

export function RunRecord({ run }: { run: RunDetail }) {
  const stats = (run.statistics ?? {}) as Record<string, unknown>;
  const scalars = Object.entries(stats).filter(([, v]) => typeof v === "number" || typeof v === "string");
  const hists = Object.entries(stats).filter(([, v]) => v && typeof v === "object" && "p99_us" in (v as object));
  const events = run.events;
  return (
    <section class="record" aria-label="Run record">
      <div class="record-cols">
        <div>
          <h2>Statistics</h2>
          {scalars.length === 0 && hists.length === 0 ? <p class="hint">None yet (written when the run ends).</p> : null}
          {scalars.length ? (
            <dl class="kv" data-testid="statistics">
              {scalars.map(([k, v]) => (
                <Fragment key={k}>
                  <dt>{k}</dt>
                  <dd>{typeof v === "number" ? (Number.isInteger(v) ? v : v.toFixed(4)) : String(v)}</dd>
                </Fragment>
              ))}
            </dl>
          ) : null}
          {hists.length ? (
            <table class="list compact">
              <thead>
                <tr>
                  <th scope="col">Timing</th>
                  <th scope="col">p50</th>
                  <th scope="col">p99</th>
                  <th scope="col">max</th>
                </tr>
              </thead>
              <tbody>{hists.map(([k, v]) => histRow(k, v))}</tbody>
            </table>
          ) : null}
          <h2>First trip</h2>
          <p data-testid="first-trip-record">{run.first_trip ? JSON.stringify(run.first_trip) : "none"}</p>
        </div>
        <div>
          <h2>Events ({events.length})</h2>
          {events.length ? (
            <table class="list compact" data-testid="events">
              <thead>
                <tr>
                  <th scope="col">t [s]</th>
                  <th scope="col">Kind</th>
                  <th scope="col">Text</th>
                  <th scope="col">By</th>
                </tr>
              </thead>
              <tbody>
                {events.map((e) => (
                  <tr key={e.id} class={`event ${e.kind}`}>
                    <td>{e.t_s == null ? "–" : e.t_s.toFixed(3)}</td>
                    <td>{e.kind}</td>
                    <td>{e.text}</td>
                    <td>{e.user ?? "worker"}</td>
                  </tr>
                ))}
              </tbody>
            </table>
          ) : (
            <p class="hint">No events.</p>
          )}
        </div>
      </div>
      <details>
        <summary>Settings frozen at start (campaign document)</summary>
        <pre class="json" data-testid="run-settings">{JSON.stringify(run.document, null, 2)}</pre>
      </details>
    </section>
  );
}
