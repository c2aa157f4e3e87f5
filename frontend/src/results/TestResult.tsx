/**
 * A test run's result on its run page: the verdict first (PASS / FAIL / ERROR with the counts;
 * "judging…" while the server judges it), the report links (HTML in a new tab, JUnit XML and
 * JSON downloads), the steps as played, and each assessment with a small plot of the signal it
 * judged over its window (the window shaded, the bound lines drawn). The record is polled until
 * the verdict is in; the result document comes from GET /api/runs/{id}/report.
 */
import { useEffect, useMemo, useState } from "preact/hooks";
import type { ApiClient } from "../api/client";
import { ApiError } from "../api/errors";
import type { RunDetail } from "../api/types";
import { ErrorText } from "../components/ErrorText";
import { onLinkClick } from "../router";
import { MiniPlot, type MiniLine } from "./MiniPlot";
import {
  assessmentWindow,
  boundLines,
  boundText,
  num,
  paddedWindow,
  rangeWith,
  type ResultAssessment,
  resultClass,
  resultText,
  type RunStep,
  summaryText,
  type TestResultDocument,
  verdictText,
  withUnit,
} from "./verdict";
import "./results.css";

const POLL_MS = 1500;

/** The verdict badge (also on the runs list and the queue pages). */
export function VerdictBadge({
  verdict,
  judging = false,
  small = false,
  testId,
}: { verdict: string | null | undefined; judging?: boolean; small?: boolean; testId?: string | undefined }) {
  return (
    <span class={`verdict ${resultClass(verdict)}${judging ? " judging" : ""}${small ? " small" : ""}`} data-testid={testId} data-verdict={verdict ?? ""}>
      {verdictText(verdict, judging)}
    </span>
  );
}

export function TestResult({ api, run: given }: { api: ApiClient; run: RunDetail }) {
  const [run, setRun] = useState<RunDetail>(given);
  const [doc, setDoc] = useState<TestResultDocument | null>(null);
  const [error, setError] = useState<unknown>(null);
  useEffect(() => setRun((r) => (given.verdict || !r.verdict || given.id !== r.id ? given : r)), [given]);

  // the verdict comes after the final status: poll the record until it is there
  const steps: RunStep[] = run.steps ?? [];
  const waiting = steps.length > 0 && !run.verdict;
  useEffect(() => {
    if (!waiting) return;
    let stop = false;
    const id = setInterval(async () => {
      try {
        const r = await api.get("/api/runs/{run_id}", { path: { run_id: run.id } });
        if (!stop) setRun(r); // its live phase too: "judging…" while it is judged
      } catch {
        /* the page shows the record's own errors */
      }
    }, POLL_MS);
    return () => {
      stop = true;
      clearInterval(id);
    };
  }, [run.id, waiting]);

  useEffect(() => {
    if (!run.verdict) return;
    let stop = false;
    api
      .get("/api/runs/{run_id}/report", { path: { run_id: run.id } })
      .then((d) => !stop && setDoc(d))
      .catch((e) => !stop && setError(e));
    return () => {
      stop = true;
    };
  }, [run.id, run.verdict]);

  if (steps.length === 0 && !run.verdict) return null;
  const judging = !run.verdict && (run.live?.judging === true || run.live?.phase === "judging");
  const path = { path: { run_id: run.id } };
  const noReport = error instanceof ApiError && error.status === 404;
  return (
    <section class="test-result" aria-label="Test result" data-testid="test-result">
      <div class="verdict-head">
        <VerdictBadge verdict={run.verdict} judging={judging} testId="run-verdict" />
        <span class="verdict-counts" data-testid="verdict-counts">
          {run.verdict ? summaryText(run.assessments_summary) : judging ? "the run ended; its assessments are being judged" : "judged when the run ends"}
        </span>
        <span class="spacer" />
        {run.verdict && !noReport ? (
          <span class="report-links">
            <a class="button small" href={api.url("/api/runs/{run_id}/report.html", path)} target="_blank" rel="noopener" data-testid="report-html">
              Report (HTML)
            </a>
            <a class="button small" href={api.url("/api/runs/{run_id}/report.xml", path)} download={`${run.id}-junit.xml`} data-testid="report-xml">
              JUnit XML
            </a>
            <a class="button small" href={api.url("/api/runs/{run_id}/report", path)} download={`${run.id}-test-result.json`} data-testid="report-json">
              JSON
            </a>
          </span>
        ) : null}
        {run.campaign_id != null ? (
          <a href={`/campaigns/${run.campaign_id}/history`} onClick={onLinkClick} data-testid="history-link">
            Campaign history
          </a>
        ) : null}
      </div>
      {run.verdict_message ? <p class="error">{run.verdict_message}</p> : null}
      {noReport ? <p class="hint">{(error as ApiError).message}</p> : <ErrorText error={error} />}
      <StepsTable steps={doc?.steps ?? steps} nominal={steps} />
      {doc ? <Assessments api={api} runId={run.id} doc={doc} steps={doc.steps} /> : run.verdict && !error ? <p class="hint">Loading the assessments…</p> : null}
    </section>
  );
}

function StepsTable({ steps, nominal }: { steps: ReadonlyArray<{ index: number; name: string; kind: string; start_s?: number | null; end_s?: number | null; status?: string | null }>; nominal: RunStep[] }) {
  if (!steps.length) return null;
  return (
    <table class="list compact steps-table" data-testid="steps-table">
      <caption>Steps</caption>
      <thead>
        <tr>
          <th scope="col">#</th>
          <th scope="col">Step</th>
          <th scope="col">Kind</th>
          <th scope="col" title="planned start and length in run time">Planned [s]</th>
          <th scope="col">Start [s]</th>
          <th scope="col">End [s]</th>
          <th scope="col">Status</th>
        </tr>
      </thead>
      <tbody>
        {steps.map((s) => {
          const n = nominal.find((x) => x.index === s.index);
          const planned = n?.nominal_start_s != null ? `${num(n.nominal_start_s)} + ${num(n.nominal_s)}` : "–";
          const ok = s.status === "completed";
          return (
            <tr key={s.index} data-step={s.name}>
              <td class="num">{s.index + 1}</td>
              <td>{s.name}</td>
              <td>{s.kind}</td>
              <td class="num">{planned}</td>
              <td class="num">{num(s.start_s)}</td>
              <td class="num">{num(s.end_s)}</td>
              <td class={`step-status ${s.status ? (ok ? "r-pass" : "r-fail") : "r-none"}`}>{s.status ?? "–"}</td>
            </tr>
          );
        })}
      </tbody>
    </table>
  );
}

function Assessments({ api, runId, doc, steps }: { api: ApiClient; runId: string; doc: TestResultDocument; steps: TestResultDocument["steps"] }) {
  return (
    <div class="assessments" data-testid="assessments">
      <h2>Assessments</h2>
      {doc.run.reference_note ? <p class="hint">{doc.run.reference_note}</p> : null}
      <div class="assessment-grid">
        {doc.assessments.map((a) => (
          <AssessmentCard key={a.id} api={api} runId={runId} a={a} steps={steps} />
        ))}
      </div>
    </div>
  );
}

function AssessmentCard({ api, runId, a, steps }: { api: ApiClient; runId: string; a: ResultAssessment; steps: TestResultDocument["steps"] }) {
  const cls = resultClass(a.result, a.severity);
  return (
    <article class={`assessment ${cls}`} data-testid="assessment" data-assessment={a.id} data-result={a.result}>
      <header>
        <span class={`result ${cls}`}>{resultText(a.result, a.severity)}</span>
        <strong>{a.id}</strong>
        <span class="title">{a.title}</span>
      </header>
      <dl class="facts">
        <dt>Step</dt>
        <dd>{a.step ?? "–"}</dd>
        <dt>Measured</dt>
        <dd data-testid="measured">{withUnit(a.measured, a.unit)}</dd>
        <dt>Bound</dt>
        <dd>{boundText(a.bound.min, a.bound.max, a.unit)}</dd>
        <dt>Margin</dt>
        <dd class={a.margin != null && a.margin < 0 ? "neg" : ""}>{withUnit(a.margin, a.unit)}</dd>
        <dt>Severity</dt>
        <dd>{a.severity}</dd>
      </dl>
      <p class="message">{a.message}</p>
      <AssessmentPlot api={api} runId={runId} a={a} steps={steps} />
    </article>
  );
}

interface PlotData {
  x: number[];
  y: (number | null)[];
  unit: string;
}

function AssessmentPlot({ api, runId, a, steps }: { api: ApiClient; runId: string; a: ResultAssessment; steps: TestResultDocument["steps"] }) {
  const win = assessmentWindow(a, steps);
  const [data, setData] = useState<PlotData | null>(null);
  const [error, setError] = useState("");
  const signal = a.signal;
  useEffect(() => {
    if (!signal || !win) return;
    let stop = false;
    const [t0, t1] = paddedWindow(win);
    api
      .get("/api/runs/{run_id}/trace", { path: { run_id: runId }, query: { signals: signal, t0, t1, max_points: 600 } })
      .then((t) => {
        if (stop) return;
        const x: number[] = [];
        const y: (number | null)[] = [];
        t.time_s.forEach((v, i) => {
          if (v == null) return;
          x.push(v);
          y.push(t.signals[signal]?.[i] ?? null);
        });
        setData({ x, y, unit: t.units[signal] ?? a.unit });
      })
      .catch((e) => !stop && setError(e instanceof Error ? e.message : String(e)));
    return () => {
      stop = true;
    };
  }, [runId, signal, win?.[0], win?.[1]]);

  const statistic = a.kind === "statistic";
  const lines: MiniLine[] = useMemo(() => {
    if (!statistic) return []; // a reference metric's bound is not on the signal's scale
    const out: MiniLine[] = boundLines(a).map((l) => ({ ...l, kind: "bound" as const }));
    if (a.measured != null && Number.isFinite(a.measured)) out.push({ value: a.measured, label: `${a.statistic ?? "measured"} ${num(a.measured)}`, kind: "measured" });
    return out;
  }, [a.id, a.measured]);
  const series = useMemo(() => (data ? [{ label: signal ?? "", color: "--c-measured", values: data.y }] : []), [data]);
  const yRange = useMemo(() => rangeWith(data?.y ?? [], lines.map((l) => l.value)), [data, lines]);

  if (!signal) return <p class="hint plot-note">No signal plot: {a.kind === "step" ? "a step's own result" : `a ${a.kind} assessment`}.</p>;
  if (!win) return <p class="hint plot-note">No plot: the step was not reached.</p>;
  if (error) return <p class="hint plot-note">No plot: {error}</p>;
  if (!data) return <p class="hint plot-note">Loading the trace…</p>;
  const note =
    a.kind === "reference"
      ? `reference: simulation run (not drawn) · ${a.statistic ?? ""} bound on the difference`
      : a.kind === "statistic" && a.statistic && !["max", "min", "max_abs", "min_abs", "final", "mean"].includes(a.statistic)
        ? `the ${a.statistic} bound drawn on the signal's scale`
        : "";
  return (
    <figure class="assessment-plot">
      <MiniPlot
        x={data.x}
        series={series}
        lines={lines}
        shade={win}
        yRange={yRange}
        height={160}
        testId="assessment-plot"
        label={`${signal} over step ${a.step ?? ""}, ${num(win[0])} to ${num(win[1])} s`}
      />
      <figcaption>
        {signal} [{data.unit}] over t {num(win[0])}–{num(win[1])} s (shaded){note ? ` · ${note}` : ""}
      </figcaption>
    </figure>
  );
}
