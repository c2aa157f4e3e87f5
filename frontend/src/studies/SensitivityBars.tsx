/**
 * Sensitivity of one output (SVG bars per parameter): Sobol's first-order S1 and total ST with
 * their confidence whiskers, or Morris's mu* (with its confidence) and sigma; the server's note
 * when the design gives no indices.
 */
import type { StudySensitivity } from "../api/types";
import { niceTicks } from "../plots/ticks";
import { axisLabels, columnLabel, formatNumber } from "./resultColumns";
import { sensitivityChart, sensitivityNote, sensitivityOutputs } from "./sensitivityData";

interface Props {
  data: StudySensitivity | null;
  output: string;
  onOutput: (o: string) => void;
}

const COLORS: Record<string, string> = {
  S1: "var(--c-measured)",
  ST: "var(--c-target)",
  "mu*": "var(--c-measured)",
  sigma: "var(--c-target)",
};
const LEGEND: Record<string, string> = {
  sobol: "(first order, total; whiskers: 95 % confidence)",
  morris: "(mean absolute elementary effect in the output's unit, its spread)",
  rbd_fast: "(RBD-FAST first-order estimate; whiskers: 95 % confidence)",
};
const W = 520;
const LEFT = 200;
const RIGHT = 16;
const ROW = 34;
const BAR = 12;

export function SensitivityBars({ data, output, onOutput }: Props) {
  const outputs = sensitivityOutputs(data);
  if (!data) return null;
  if (!outputs.length) {
    return (
      <div class="sensitivity" data-testid="sensitivity-bars" data-method={data.method}>
        <div class="hint" data-testid="sensitivity-note">
          <Note note={data.note || "This design gives no sensitivity indices (a Saltelli design gives Sobol indices, a Morris design elementary effects)."} />
        </div>
      </div>
    );
  }
  const chosen = outputs.includes(output) ? output : outputs[0]!;
  const chart = sensitivityChart(data.method, data.outputs[chosen] ?? []);
  const pw = W - LEFT - RIGHT;
  const H = 30 + chart.groups.length * ROW + 24;
  const sx = (v: number) => LEFT + ((v - chart.min) / (chart.max - chart.min)) * pw;
  const ticks = niceTicks(chart.min, chart.max, pw, 60);
  const labels = axisLabels(ticks);
  return (
    <div class="sensitivity" data-testid="sensitivity-bars" data-method={data.method}>
      <div class="toolbar">
        <label class="inline">
          Output{" "}
          <select value={chosen} onChange={(e) => onOutput((e.target as HTMLSelectElement).value)} data-testid="sensitivity-output">
            {outputs.map((o) => (
              <option key={o} value={o}>
                {columnLabel(o)}
              </option>
            ))}
          </select>
        </label>
        <span class="legend">
          {chart.series.map((s) => (
            <span key={s} class="legend-item">
              <span class="bar-swatch" style={{ background: COLORS[s] }} /> {s}
            </span>
          ))}
          <span class="sub"> {LEGEND[data.method] ?? ""}</span>
        </span>
      </div>
      {data.note ? (
        <div class="hint">
          <Note note={data.note} />
        </div>
      ) : null}
      <svg viewBox={`0 0 ${W} ${H}`} width={W} height={H} role="img" aria-label={`Sensitivity of ${columnLabel(chosen)} (${data.method})`}>
        {ticks.map((t, i) => (
          <g key={t}>
            <line class="grid" x1={sx(t)} x2={sx(t)} y1={20} y2={H - 20} />
            <text class="tick" x={sx(t)} y={H - 6} text-anchor="middle">
              {labels[i]}
            </text>
          </g>
        ))}
        <line class="zero" x1={sx(0)} x2={sx(0)} y1={20} y2={H - 20} />
        {chart.groups.map((g, gi) => {
          const y0 = 24 + gi * ROW;
          return (
            <g key={g.parameter} data-parameter={g.parameter}>
              <text class="tick" x={LEFT - 6} y={y0 + BAR + 2} text-anchor="end">
                {g.parameter.length > 30 ? `…${g.parameter.slice(-29)}` : g.parameter}
                <title>{g.parameter}</title>
              </text>
              {g.bars.map((b) => {
                const si = chart.series.indexOf(b.label);
                const y = y0 + si * (BAR + 2);
                const a = sx(Math.min(0, b.value));
                const z = sx(Math.max(0, b.value));
                return (
                  <g key={b.label} data-bar={b.label}>
                    <rect x={a} y={y} width={Math.max(1, z - a)} height={BAR} fill={COLORS[b.label]}>
                      <title>
                        {g.parameter} {b.label} = {formatNumber(b.value)}
                        {b.lo !== null && b.hi !== null ? ` (±${formatNumber((b.hi - b.lo) / 2)})` : ""}
                      </title>
                    </rect>
                    {b.lo !== null && b.hi !== null ? (
                      <g class="whisker">
                        <line x1={sx(b.lo)} x2={sx(b.hi)} y1={y + BAR / 2} y2={y + BAR / 2} />
                        <line x1={sx(b.lo)} x2={sx(b.lo)} y1={y + 2} y2={y + BAR - 2} />
                        <line x1={sx(b.hi)} x2={sx(b.hi)} y1={y + 2} y2={y + BAR - 2} />
                      </g>
                    ) : null}
                  </g>
                );
              })}
            </g>
          );
        })}
      </svg>
    </div>
  );
}

const sentence = (t: string) => (t ? `${t[0]!.toUpperCase()}${t.slice(1)}${t.endsWith(".") ? "" : "."}` : "");

/** The server's note: its head, then the outputs without indices, grouped by why. */
function Note({ note }: { note: string }) {
  const { head, missing } = sensitivityNote(note);
  return (
    <>
      <p>{sentence(head)}</p>
      {missing.length ? (
        <ul class="sensitivity-missing">
          {missing.map((m) => (
            <li key={m.reason}>
              No indices for {m.outputs.length ? m.outputs.map(columnLabel).join(", ") : "some outputs"}: {m.reason}.
            </li>
          ))}
        </ul>
      ) : null}
    </>
  );
}
