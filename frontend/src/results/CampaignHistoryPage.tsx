/**
 * A campaign's history (GET /api/campaigns/{id}/history): one small trend chart per assessment
 * id (x: the judged runs in order, y: the measured value, the bound lines dashed, points
 * coloured pass / fail / error; hovering names the run), and the judged runs with their
 * verdicts, newest first, linking to the runs. Says so when nothing was judged yet.
 */
import { useEffect, useMemo, useState } from "preact/hooks";
import type { CampaignPublic } from "../api/types";
import { ErrorText } from "../components/ErrorText";
import { onLinkClick } from "../router";
import type { Session } from "../session";
import { MiniPlot, type MiniLine } from "./MiniPlot";
import { VerdictBadge } from "./TestResult";
import { boundText, resultClass, versionChanges, type CampaignHistory, pointsOf, rangeWith, trendOf, verdictCounts, withUnit } from "./verdict";
import "./results.css";

const RESULT_COLORS: Array<[string, string]> = [
  ["pass", "--c-green"],
  ["fail", "--c-vermillion"],
  ["error", "--c-purple"],
];

export function CampaignHistoryPage({ session, id }: { session: Session; id: number }) {
  const api = session.api;
  const [history, setHistory] = useState<CampaignHistory | null>(null);
  const [campaign, setCampaign] = useState<CampaignPublic | null>(null);
  const [error, setError] = useState<unknown>(null);

  useEffect(() => {
    let stop = false;
    const load = () =>
      api
        .get("/api/campaigns/{campaign_id}/history", { path: { campaign_id: id } })
        .then((h) => {
          if (stop) return;
          setHistory(h);
          setError(null);
        })
        .catch((e) => !stop && setError(e));
    void load();
    api
      .get("/api/campaigns/{campaign_id}", { path: { campaign_id: id } })
      .then((c) => !stop && setCampaign(c))
      .catch(() => {});
    const timer = setInterval(load, 10_000); // a run judged meanwhile shows up
    return () => {
      stop = true;
      clearInterval(timer);
    };
  }, [id]);

  const counts = useMemo(() => {
    const c: Record<string, number> = {};
    for (const r of history?.runs ?? []) c[r.verdict] = (c[r.verdict] ?? 0) + 1;
    return verdictCounts(c);
  }, [history]);

  return (
    <main class="page" aria-labelledby="history-title">
      <div class="page-head">
        <h1 id="history-title">History of {campaign?.name ?? `campaign ${id}`}</h1>
        <a href={`/campaigns/${id}`} onClick={onLinkClick}>
          The campaign
        </a>
        <a href={`/runs?campaign_id=${id}`} onClick={onLinkClick}>
          All its runs
        </a>
      </div>
      <ErrorText error={error} />
      {history === null ? (
        error ? null : (
          <p>Loading…</p>
        )
      ) : history.runs.length === 0 ? (
        <p class="empty" data-testid="history-empty">
          No judged runs of this campaign yet: a run of a test campaign is judged when it ends, and shows up here.
        </p>
      ) : (
        <>
          <div class="counts-row" data-testid="history-counts">
            <span>
              {history.runs.length} judged run{history.runs.length === 1 ? "" : "s"}:
            </span>
            {counts.map(([k, n]) => (
              <span key={k} class="count-chip">
                <VerdictBadge verdict={k} small /> <b>{n}</b>
              </span>
            ))}
            <span class="legend-dots" aria-hidden="true">
              <span>
                <span class="dot r-pass" />
                pass
              </span>
              <span>
                <span class="dot r-fail" />
                fail
              </span>
              <span>
                <span class="dot r-error" />
                error
              </span>
            </span>
          </div>
          <h2>Trends, oldest run first</h2>
          <div class="trend-grid" data-testid="trends">
            {history.assessments.map((a) => (
              <TrendCard key={a.id} history={history} id={a.id} />
            ))}
          </div>
          <RunsTable history={history} />
        </>
      )}
    </main>
  );
}

function TrendCard({ history, id }: { history: CampaignHistory; id: string }) {
  const t = useMemo(() => trendOf(history, id), [history, id]);
  const [hover, setHover] = useState<number | null>(null);
  const lines: MiniLine[] = useMemo(() => {
    const out: MiniLine[] = [];
    if (t.boundMax != null) out.push({ value: t.boundMax, label: "max", kind: "bound" });
    if (t.boundMin != null) out.push({ value: t.boundMin, label: "min", kind: "bound", below: true });
    return out;
  }, [t]);
  const series = useMemo(
    () => [
      { label: "measured", color: "--plot-grid", values: t.measured, width: 1 },
      ...RESULT_COLORS.map(([r, c]) => ({ label: r, color: c, values: pointsOf(t, r), points: true })),
    ],
    [t],
  );
  const yRange = useMemo(() => rangeWith(t.measured, lines.map((l) => l.value)), [t, lines]);
  const x = useMemo(() => t.x.map((v) => v), [t]);
  const marks = useMemo(() => versionChanges(t), [t]);
  const i = hover !== null && hover >= 0 && hover < t.x.length ? hover : t.x.length - 1;
  return (
    <section class="trend-card" data-testid="trend" data-assessment={id}>
      <h3>
        {id} <span class="sub">{t.title}</span>
      </h3>
      <figure class="trend">
        <MiniPlot
          x={x}
          series={series}
          lines={lines}
          marks={marks}
          yRange={yRange}
          xRange={[0.5, t.x.length + 0.5]}
          xIncr={1}
          height={130}
          label={`${id}: measured value per judged run`}
          onHover={setHover}
          xValues={(_u, splits) => splits.map((v) => (Number.isInteger(v) && v >= 1 ? `#${v}` : ""))}
        />
        <figcaption>
          bound {boundText(t.boundMin, t.boundMax, t.unit)} · x: judged runs in order{marks.length ? " · dashed: a new campaign version" : ""}
        </figcaption>
      </figure>
      <div class="hover" data-testid="trend-hover">
        {hover !== null ? "" : "newest: "}#{t.x[i]} run{" "}
        <a href={`/runs/${encodeURIComponent(t.runIds[i] ?? "")}`} onClick={onLinkClick}>
          {t.runIds[i]}
        </a>{" "}
        ({t.modes[i]}{t.versions[i] != null ? `, campaign v${t.versions[i]}` : ""}) · {withUnit(t.measured[i], t.unit)} · <span class={`result ${resultClass(t.results[i])}`}>{t.results[i] || "not assessed"}</span>
      </div>
    </section>
  );
}

function RunsTable({ history }: { history: CampaignHistory }) {
  return (
    <table class="list results-table" data-testid="history-runs">
      <caption>Judged runs, newest first</caption>
      <thead>
        <tr>
          <th scope="col">Run</th>
          <th scope="col">Started</th>
          <th scope="col">Version</th>
          <th scope="col">Mode</th>
          <th scope="col">Status</th>
          <th scope="col">Verdict</th>
          <th scope="col">Assessments</th>
        </tr>
      </thead>
      <tbody>
        {history.runs.map((r) => {
          const failed = r.assessments.filter((a) => a.result !== "pass");
          return (
            <tr key={r.run_id} data-run={r.run_id}>
              <td class="nowrap">
                <a href={`/runs/${encodeURIComponent(r.run_id)}`} onClick={onLinkClick}>
                  {r.run_id}
                </a>
              </td>
              <td class="nowrap">{new Date(r.created_at).toLocaleString()}</td>
              <td>{r.campaign_version != null ? `v${r.campaign_version}` : "–"}</td>
              <td>{r.mode}</td>
              <td class={`status ${r.status}`}>{r.status}</td>
              <td>
                <VerdictBadge verdict={r.verdict} small />
              </td>
              <td>
                {r.assessments.length - failed.length} of {r.assessments.length} passed
                {failed.length ? <div class="sub">not passed: {failed.map((a) => `${a.id} (${a.result})`).join(", ")}</div> : null}
              </td>
            </tr>
          );
        })}
      </tbody>
    </table>
  );
}
