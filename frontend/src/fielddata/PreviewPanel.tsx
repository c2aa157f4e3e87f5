/** The import preview: the four cycle columns and the measured outputs as resampled, warnings and bridged gaps. */
import { useMemo } from "preact/hooks";
import { TimeCursor } from "../plots/cursor";
import { StaticPlot } from "../plots/StaticPlot";
import { previewPlots, spanOf } from "./measuredSeries";
import type { ImportPreview } from "./types";

export function PreviewPanel({ preview }: { preview: ImportPreview }) {
  const cursor = useMemo(() => new TimeCursor(), []);
  const plots = useMemo(() => previewPlots(preview), [preview]);
  const span = spanOf(preview.cycle.time_s.length ? preview.cycle.time_s : preview.reference.time_s);
  const gaps = useMemo(() => preview.bridged_gaps.map((g): [number, number] => [g.start_s, g.end_s]), [preview]);
  return (
    <section class="import-preview" aria-labelledby="preview-title" data-testid="import-preview">
      <h2 id="preview-title">Preview</h2>
      <p data-testid="preview-facts">
        {preview.duration_s.toFixed(2)} s · {preview.rows} rows at {(preview.sample_period_s * 1e3).toPrecision(3)} ms
      </p>
      {preview.warnings.length ? (
        <ul class="warnings" data-testid="preview-warnings">
          {preview.warnings.map((w) => (
            <li key={w} class="warning">
              {w}
            </li>
          ))}
        </ul>
      ) : null}
      {preview.bridged_gaps.length ? (
        <p class="info" data-testid="bridged-gaps">
          Bridged gaps (shaded):{" "}
          {preview.bridged_gaps.map((g) => `${g.channel} ${g.start_s.toFixed(3)}–${g.end_s.toFixed(3)} s`).join("; ")}
        </p>
      ) : null}
      {plots.map((p) => (
        <StaticPlot key={p.spec.id} spec={p.spec} data={p.data} xRange={span} cursor={cursor} gaps={gaps} height={150} />
      ))}
    </section>
  );
}
