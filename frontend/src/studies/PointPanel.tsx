/**
 * One point of a study: its parameter values, figures, assessments (measured, result), verdict
 * and error, its trace plotted when the study recorded one, and "make a campaign from this
 * point" (engineers: a name, then the new campaign's editor).
 */
import { useEffect, useState } from "preact/hooks";
import type { StudiesApi, StudyPoint } from "../api/studies";
import { ErrorText } from "../components/ErrorText";
import { PALETTE } from "../plots/StaticPlot";
import { MiniPlot } from "../results/MiniPlot";
import { navigate } from "../router";
import { formatCell, paddedRange } from "./resultColumns";

interface Props {
  studies: StudiesApi;
  studyId: number;
  studyName: string;
  index: number;
  canEdit: boolean;
  onClose: () => void;
}

export function PointPanel({ studies, studyId, studyName, index, canEdit, onClose }: Props) {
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

  const signals = point?.trace ? Object.keys(point.trace).filter((k) => k !== "time_s") : [];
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
            <KeyValues title="Parameters" values={point.values} testId="point-values" />
            <KeyValues title="Figures" values={point.figures} testId="point-figures" />
            {Object.keys(point.assessments).length ? (
              <div>
                <h4>Assessments</h4>
                <table class="list compact" data-testid="point-assessments">
                  <tbody>
                    {Object.entries(point.assessments).map(([id, a]) => (
                      <tr key={id}>
                        <th scope="row">{id}</th>
                        <td class="num">{formatCell(a.measured)}</td>
                        <td class={`status ${a.result}`}>{a.result}</td>
                      </tr>
                    ))}
                  </tbody>
                </table>
              </div>
            ) : null}
          </div>
          {point.trace && signals.length ? (
            <div class="point-trace" data-testid="point-trace">
              <h4>Trace</h4>
              {signals.map((s, i) => {
                const vals = point.trace![s] ?? [];
                return (
                  <div key={s} class="point-trace-plot">
                    <div class="sub">{s}</div>
                    <MiniPlot
                      x={point.trace!.time_s}
                      series={[{ label: s, color: PALETTE[i % PALETTE.length]!, values: vals }]}
                      yRange={paddedRange(vals.filter((v) => Number.isFinite(v)))}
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

function KeyValues({ title, values, testId }: { title: string; values: Record<string, number | null>; testId: string }) {
  const entries = Object.entries(values);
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
            </tr>
          ))}
        </tbody>
      </table>
    </div>
  );
}
