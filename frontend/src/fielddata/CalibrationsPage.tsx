/** The calibrations (/calibrations): newest first, with their status; engineers start a new one. */
import { useEffect, useMemo, useState } from "preact/hooks";
import { ErrorText } from "../components/ErrorText";
import { onLinkClick } from "../router";
import type { Session } from "../session";
import { formatWhen } from "./CycleProvenance";
import { newestFirst } from "./calibrationView";
import { FieldDataApi } from "./fieldApi";
import type { CalibrationSummary } from "./types";
import "./fielddata.css";

export function CalibrationsPage({ session }: { session: Session }) {
  const fd = useMemo(() => new FieldDataApi(session.api), [session.api]);
  const [list, setList] = useState<CalibrationSummary[] | null>(null);
  const [error, setError] = useState<unknown>(null);
  useEffect(() => {
    let stop = false;
    fd.calibrations()
      .then((l) => !stop && setList(newestFirst(l)))
      .catch((e) => !stop && setError(e));
    return () => {
      stop = true;
    };
  }, []);
  const canEdit = session.can("engineer");
  return (
    <main class="page calibrations">
      <div class="page-head">
        <h1>Calibrations</h1>
        {canEdit ? (
          <>
            <a class="button" href="/calibrations/new" onClick={onLinkClick} data-testid="new-calibration">
              New calibration
            </a>
            <a href="/cycles/import" onClick={onLinkClick} data-testid="import-log-link">
              Import a measured log
            </a>
          </>
        ) : null}
      </div>
      <p class="hint">A calibration fits the machine file's parameters so that a simulation of a measured cycle matches its measurement.</p>
      <ErrorText error={error} />
      {list ? (
        list.length ? (
          <table class="list" data-testid="calibrations-list">
            <thead>
              <tr>
                <th scope="col">Name</th>
                <th scope="col">Status</th>
                <th scope="col">Machine</th>
                <th scope="col">Cycle</th>
                <th scope="col">By</th>
                <th scope="col">Created</th>
                <th scope="col">Ended</th>
              </tr>
            </thead>
            <tbody>
              {list.map((c) => (
                <tr key={c.id} data-calibration={c.id}>
                  <td>
                    <a href={`/calibrations/${encodeURIComponent(String(c.id))}`} onClick={onLinkClick}>
                      {c.name}
                    </a>
                  </td>
                  <td>
                    <span class={`badge status ${c.status}`}>{c.status}</span>
                  </td>
                  <td>{c.machine}</td>
                  <td>{c.cycle}</td>
                  <td>{c.created_by}</td>
                  <td class="nowrap">{formatWhen(c.created_at)}</td>
                  <td class="nowrap">{c.ended_at ? formatWhen(c.ended_at) : "–"}</td>
                </tr>
              ))}
            </tbody>
          </table>
        ) : (
          <p data-testid="calibrations-empty">No calibration yet.</p>
        )
      ) : !error ? (
        <p>Loading…</p>
      ) : null}
    </main>
  );
}
