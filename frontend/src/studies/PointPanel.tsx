/**
 * One point of a study: its parameter values, figures, assessments (measured, result), verdict
 * and error, its trace plotted when the study recorded one, and "make a campaign from this
 * point" (engineers: a name, then the new campaign's editor).
 */
import { useEffect, useState } from "preact/hooks";
import type { StudiesApi } from "../api/studies";
import type { ResultColumn, StudyPoint } from "../api/types";
import { ErrorText } from "../components/ErrorText";
import { PALETTE } from "../plots/StaticPlot";
import { MiniPlot } from "../results/MiniPlot";
import { navigate } from "../router";
import { pointAssessments, pointNumbers, pointTrace } from "./pointView";
import { columnUnit, formatCell, paddedRange } from "./resultColumns";

interface Props {
  columns: ResultColumn[]; // the results' columns: the units of its values and figures
  studies: StudiesApi;
  studyId: number;
  studyName: string;
  index: number;
  canEdit: boolean;
  onClose: () => void;
}

export function PointPanel({ columns, studies, studyId, studyName, index, canEdit, onClose }: Props) {
  const [point, setPoint] = useState<StudyPoint | null>(null);
  const [error, setError] = useState<unknown>(null);
  const [makeError, setMakeError] = useState<unknown>(null);

  useEffect(() => {
    let stop = false;
    setPoint(null);
    setError(null);
    studies
      .point(studyId, index)
      .then((p) => !stop && setPoint(p))
      .catch((e) => !stop && setError(e));
    return () => {
      stop = true;
    };
  }, [studyId, index]);

  const makeCampaign = async () => {
    const name = window.prompt("Name of the new campaign (this point's parameter values as its machine overrides):", `${studyName}-p${index}`);
    if (!name) return;
    setMakeError(null);
    try {
      const c = await studies.campaignFromPoint(studyId, index, name.trim(), `From point ${index} of study ${studyName}`);
      navigate(`/campaigns/${c.id}`);
    } catch (e) {
      setMakeError(e);
    }
  };

  const trace = point ? pointTrace(point.trace) : null;
  const unitOf = (column: string) => {
    const c = columns.find((x) => x.name === column);
    return c ? columnUnit(c) : "";
  };
  const assessments = point ? pointAssessments(point.assessments) : [];
  return (
    <section class="point-panel" data-testid="point-panel" data-index={index} aria-labelledby="point-title">
      <div class="page-head">
        <h3 id="point-title">Point {index}</h3>
        {point ? <span class={`status ${point.status}`}>{point.status}</span> : null}
        {point?.verdict ? <span class="badge" data-testid="point-verdict">{point.verdict}</span> : null}
        <span class="spacer" />
        {canEdit && point ? (
          <button type="button" class="small" onClick={() => void makeCampaign()} data-testid="make-campaign">
            Make a campaign from this point
          </button>
        ) : null}
        <button type="button" class="small" onClick={onClose} aria-label="Close the point">
          Close
        </button>
      </div>
      <ErrorText error={error} />
      <ErrorText error={makeError} />
      {!point && !error ? <p>Loading…</p> : null}
      {point ? (
        <>
          {point.error ? <p class="error">{point.error}</p> : null}
          <div class="point-cols">
            <KeyValues title="Parameters" entries={pointNumbers(point.values)} unitOf={(k) => unitOf(`p:${k}`)} testId="point-values" />
            <KeyValues title="Figures" entries={pointNumbers(point.figures)} unitOf={(k) => unitOf(`f:${k}`)} testId="point-figures" />
            {assessments.length ? (
              <div>
                <h4>Assessments</h4>
                <table class="list compact" data-testid="point-assessments">
                  <tbody>
                    {assessments.map((a) => (
                      <tr key={a.id}>
                        <th scope="row">{a.id}</th>
                        <td class="num">{formatCell(a.measured)}</td>
                        <td class={`status ${a.result}`}>{a.result}</td>
                      </tr>
                    ))}
                  </tbody>
                </table>
              </div>
            ) : null}
          </div>
          {trace ? (
            <div class="point-trace" data-testid="point-trace">
              <h4>Trace</h4>
              {trace.signals.map(([s, vals], i) => {
                return (
                  <div key={s} class="point-trace-plot">
                    <div class="sub">{s}</div>
                    <MiniPlot
                      x={trace.time}
                      series={[{ label: s, color: PALETTE[i % PALETTE.length]!, values: vals }]}
                      yRange={paddedRange(vals.filter((v): v is number => v !== null && Number.isFinite(v)))}
                      xLabel="time [s]"
                      height={130}
                      label={`${s} of point ${index} over time`}
                    />
                  </div>
                );
              })}
            </div>
          ) : null}
        </>
      ) : null}
    </section>
  );
}

function KeyValues({ title, entries, unitOf, testId }: { title: string; entries: [string, number | null][]; unitOf: (key: string) => string; testId: string }) {
  if (!entries.length) return null;
  return (
    <div>
      <h4>{title}</h4>
      <table class="list compact" data-testid={testId}>
        <tbody>
          {entries.map(([k, v]) => (
            <tr key={k}>
              <th scope="row">{k}</th>
              <td class="num">{formatCell(v)}</td>
              <td class="unit">{unitOf(k)}</td>
            </tr>
          ))}
        </tbody>
      </table>
    </div>
  );
}
