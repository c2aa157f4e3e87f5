/**
 * Studies: the list (state, design size, progress while running, from the live store or a
 * poll), "New study" for engineers, delete for engineers (the server checks the role).
 */
import { useEffect, useMemo, useState } from "preact/hooks";
import { StudiesApi } from "../api/studies";
import type { StudyPublic } from "../api/types";
import { ErrorText } from "../components/ErrorText";
import type { LiveStore } from "../live/store";
import { useObservable } from "../observable";
import { onLinkClick } from "../router";
import type { Session } from "../session";
import { StudyProgressBar, StudyStateBadge } from "./StudyProgress";
import { documentSummary } from "./studyDocument";
import { ACTIVE_STATES, progressOf } from "./studyProgress";
import "./studies.css";

const POLL_MS = 2000;

export function StudiesPage({ session, store }: { session: Session; store: LiveStore }) {
  useObservable(store);
  const studies = useMemo(() => new StudiesApi(session.api), [session.api]);
  const canEdit = session.can("engineer");
  const [rows, setRows] = useState<StudyPublic[] | null>(null);
  const [error, setError] = useState<unknown>(null);
  const [info, setInfo] = useState("");
  const [tick, setTick] = useState(0);

  // the list again when a live study changes state (started, ended) ...
  const liveKey = (store.studies ?? []).map((s) => `${s.id}:${s.state}`).join(",");
  useEffect(() => {
    let stop = false;
    studies
      .list()
      .then((r) => {
        if (stop) return;
        setRows(r);
        setError(null);
      })
      .catch((e) => !stop && setError(e));
    return () => {
      stop = true;
    };
  }, [liveKey, tick]);

  // ... and every 2 s while one runs and the server sends no live progress
  const running = (rows ?? []).some((r) => ACTIVE_STATES.has(r.state));
  useEffect(() => {
    if (!running || store.studies !== null) return;
    const t = setInterval(() => setTick((n) => n + 1), POLL_MS);
    return () => clearInterval(t);
  }, [running, store.studies !== null]);

  const remove = async (s: StudyPublic) => {
    if (!window.confirm(`Delete study ${s.name} and its results?`)) return;
    setError(null);
    try {
      await studies.remove(s.id);
      setInfo(`Deleted ${s.name}.`);
      setTick((n) => n + 1);
    } catch (e) {
      setError(e);
    }
  };

  return (
    <main class="page" aria-labelledby="studies-title">
      <div class="page-head">
        <h1 id="studies-title">Studies</h1>
        {canEdit ? (
          <a class="button primary" href="/studies/new" onClick={onLinkClick} data-testid="new-study">
            New study
          </a>
        ) : null}
      </div>
      <p class="hint">Parameter sweeps, designs of experiments and sensitivity over a campaign, run in simulation on the cluster.</p>
      <ErrorText error={error} />
      {info ? <p class="info" role="status">{info}</p> : null}
      {rows === null ? (
        error ? null : <p>Loading…</p>
      ) : rows.length === 0 ? (
        <p class="empty" data-testid="studies-list">
          No studies yet.
        </p>
      ) : (
        <table class="list" data-testid="studies-list">
          <thead>
            <tr>
              <th scope="col">Name</th>
              <th scope="col">Campaign</th>
              <th scope="col">Design</th>
              <th scope="col">Points</th>
              <th scope="col">State</th>
              <th scope="col">Progress</th>
              <th scope="col">Updated</th>
              {canEdit ? <th scope="col">Actions</th> : null}
            </tr>
          </thead>
          <tbody>
            {rows.map((s) => {
              const p = progressOf(s, store.study(s.id));
              return (
                <tr key={s.id} data-study={s.name}>
                  <td>
                    <a href={`/studies/${s.id}`} onClick={onLinkClick}>
                      {s.name}
                    </a>
                    {s.description ? <div class="sub">{s.description}</div> : null}
                  </td>
                  <td>{s.campaign_name}</td>
                  <td>{documentSummary(s.document).design}</td>
                  <td class="num">{s.points}</td>
                  <td>
                    <StudyStateBadge state={p.state} />
                  </td>
                  <td class="study-progress-cell">
                    {ACTIVE_STATES.has(p.state) || p.done > 0 ? <StudyProgressBar p={p} detail={false} testId="study-row-progress" /> : "–"}
                  </td>
                  <td>{new Date(s.updated_at).toLocaleString()}</td>
                  {canEdit ? (
                    <td>
                      <div class="actions">
                        <a href={`/studies/${s.id}`} onClick={onLinkClick}>
                          Edit
                        </a>
                        <button type="button" class="small danger" disabled={ACTIVE_STATES.has(p.state)} onClick={() => void remove(s)}>
                          Delete
                        </button>
                      </div>
                    </td>
                  ) : null}
                </tr>
              );
            })}
          </tbody>
        </table>
      )}
    </main>
  );
}
