/**
 * A study's results: the table (server-side sort and paging), a scatter plot of an output
 * against a parameter, parallel coordinates, the sensitivity bars, the open point and the
 * export links. Fetched again as points complete (at most every 2 s).
 */
import { useEffect, useMemo, useState } from "preact/hooks";
import type { StudiesApi } from "../api/studies";
import type { ResultColumn, ResultRow, StudyResults as Results, StudyPublic, StudySensitivity } from "../api/types";
import { ErrorText } from "../components/ErrorText";
import type { Session } from "../session";
import { ParallelPlot } from "./ParallelPlot";
import { type Brushes, brushText, brushedIndices, withBrush } from "./parallelCoordinates";
import { PointPanel } from "./PointPanel";
import { ResultsTable } from "./ResultsTable";
import { ScatterPlot } from "./ScatterPlot";
import { SensitivityBars } from "./SensitivityBars";
import { columnHeader, plotColumns } from "./resultColumns";

const PAGE = 25;
const PLOT_LIMIT = 5000; // points drawn at most
const THROTTLE_MS = 2000;
const OPTIONAL = new Set(["error", "verdict"]);

interface Props {
  session: Session;
  studies: StudiesApi;
  study: StudyPublic;
  refreshKey: string; // changes as points complete
  canEdit: boolean;
}

/** `value`, but changing at most once every `ms` (the newest value wins). */
function useThrottled<T>(value: T, ms: number): T {
  const [out, setOut] = useState(value);
  const [last, setLast] = useState(0);
  useEffect(() => {
    const wait = Math.max(0, last + ms - Date.now());
    const t = setTimeout(() => {
      setOut(value);
      setLast(Date.now());
    }, wait);
    return () => clearTimeout(t);
  }, [value]);
  return out;
}

export function StudyResults({ studies, study, refreshKey, canEdit }: Props) {
  const key = useThrottled(refreshKey, THROTTLE_MS);
  const [sort, setSort] = useState("index");
  const [order, setOrder] = useState<"asc" | "desc">("asc");
  const [offset, setOffset] = useState(0);
  const [page, setPage] = useState<Results | null>(null);
  const [all, setAll] = useState<ResultRow[]>([]);
  const [sens, setSens] = useState<StudySensitivity | null>(null);
  const [error, setError] = useState<unknown>(null);
  const [selected, setSelected] = useState<number | null>(null);
  const [xName, setX] = useState("");
  const [yName, setY] = useState("");
  const [colorBy, setColorBy] = useState("");
  const [sensOutput, setSensOutput] = useState("");
  const [brushes, setBrushes] = useState<Brushes>({}); // the parallel plot's filter

  useEffect(() => {
    const ctl = new AbortController();
    studies
      .results(study.id, { sort, order, limit: PAGE, offset }, ctl.signal)
      .then((r) => {
        setPage(r);
        setError(null);
      })
      .catch((e) => !ctl.signal.aborted && setError(e));
    return () => ctl.abort();
  }, [study.id, sort, order, offset, key]);

  useEffect(() => {
    const ctl = new AbortController();
    studies
      .results(study.id, { sort: "index", order: "asc", limit: PLOT_LIMIT, offset: 0 }, ctl.signal)
      .then((r) => setAll(r.rows))
      .catch(() => {}); // the table shows the error
    studies
      .sensitivity(study.id)
      .then((s) => !ctl.signal.aborted && setSens(s))
      .catch(() => !ctl.signal.aborted && setSens(null));
    return () => ctl.abort();
  }, [study.id, key]);

  const columns = page?.columns ?? [];
  // "error" and "verdict" only when a point has one (a verdict: a test campaign's points)
  const shown = columns.filter((c) => !OPTIONAL.has(c.name) || all.length === 0 || all.some((r) => r[c.name] !== null && r[c.name] !== ""));
  const { inputs, outputs } = useMemo(() => plotColumns(columns), [columns.map((c) => c.name).join(",")]);
  const x = inputs.find((c) => c.name === xName) ?? inputs[0];
  const y = outputs.find((c) => c.name === yName) ?? outputs[0];
  const color = outputs.find((c) => c.name === colorBy) ?? outputs[0];
  const links = studies.links(study.id);

  const kept = useMemo(() => brushedIndices(all, brushes), [all, brushes]);
  const filter = brushText(brushes, columns);

  const sortBy = (c: string) => {
    if (c === sort) setOrder(order === "asc" ? "desc" : "asc");
    else {
      setSort(c);
      setOrder("asc");
    }
    setOffset(0);
  };

  return (
    <section class="study-results" aria-labelledby="results-title">
      <div class="page-head">
        <h2 id="results-title">Results</h2>
        <span class="tabs-inline exports">
          <a href={links.csv} download data-testid="export-csv">
            CSV
          </a>
          ·
          <a href={links.parquet} download data-testid="export-parquet">
            Parquet
          </a>
          ·
          <a href={links.toml} download data-testid="export-toml">
            study.toml
          </a>
        </span>
      </div>
      <ErrorText error={error} />
      {kept ? (
        <div class="brush-filter info" role="status" data-testid="brush-filter" data-count={kept.size}>
          <span>
            Filter from the parallel plot: {filter.join("; ")} — <strong>{kept.size}</strong> of {all.length} points inside (the others faded)
          </span>
          <button type="button" class="small" onClick={() => setBrushes({})} data-testid="clear-brushes">
            Clear filter
          </button>
        </div>
      ) : null}
      {page ? (
        <ResultsTable
          kept={kept}
          columns={shown}
          rows={page.rows}
          total={page.total}
          sort={sort}
          order={order}
          offset={offset}
          limit={PAGE}
          selected={selected}
          onSort={sortBy}
          onPage={setOffset}
          onOpen={setSelected}
        />
      ) : error ? null : (
        <p>Loading…</p>
      )}
      {selected !== null ? (
        <PointPanel columns={columns} studies={studies} studyId={study.id} studyName={study.name} index={selected} canEdit={canEdit} onClose={() => setSelected(null)} />
      ) : null}
      {x && y ? (
        <div class="study-plots">
          <div>
            <div class="toolbar">
              <ColumnSelect label="Output" columns={outputs} value={y.name} onChange={setY} testId="scatter-y" />
              <ColumnSelect label="against" columns={inputs} value={x.name} onChange={setX} testId="scatter-x" />
            </div>
            <ScatterPlot rows={all} x={x} y={y} selected={selected} onOpen={setSelected} kept={kept} />
          </div>
          <div>
            <div class="toolbar">
              <ColumnSelect label="Colour by" columns={outputs} value={color?.name ?? ""} onChange={setColorBy} testId="parallel-color" />
            </div>
            <ParallelPlot
              rows={all}
              columns={[...inputs, ...outputs]}
              colorBy={color?.name ?? null}
              selected={selected}
              onOpen={setSelected}
              brushes={brushes}
              onBrush={(c, b) => setBrushes((now) => withBrush(now, c, b))}
            />
          </div>
        </div>
      ) : page && page.total > 0 ? (
        <p class="hint">No numeric outputs to plot yet.</p>
      ) : null}
      <h3>Sensitivity</h3>
      {sens ? <SensitivityBars data={sens} output={sensOutput} onOutput={setSensOutput} /> : <p class="hint">No sensitivity yet.</p>}
    </section>
  );
}

function ColumnSelect({ label, columns, value, onChange, testId }: { label: string; columns: ResultColumn[]; value: string; onChange: (v: string) => void; testId: string }) {
  return (
    <label class="inline">
      {label}{" "}
      <select value={value} onChange={(e) => onChange((e.target as HTMLSelectElement).value)} data-testid={testId}>
        {columns.map((c) => (
          <option key={c.name} value={c.name}>
            {columnHeader(c)}
          </option>
        ))}
      </select>
    </label>
  );
}
