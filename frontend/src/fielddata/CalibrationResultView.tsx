/**
 * A finished calibration's result: per parameter the initial and fitted value, its 95 %
 * confidence interval and whether it ended at a bound; per signal the RMS residual before and
 * after (in % of the measured range); the cost; the parameters' correlation; the machine file
 * written, with a link to a campaign on it.
 */
import { onLinkClick } from "../router";
import { prettyUnit } from "../plots/tracePlots";
import { machineNameOf } from "./calibrationView";
import type { CalibrationResult } from "./types";

const g = (v: number | null | undefined, digits = 4) => (v === null || v === undefined || !Number.isFinite(v) ? "–" : Number(v.toPrecision(digits)).toString());

/** A residual in % of the measured range ("–": the server could not say, e.g. a flat measurement). */
const pct = (v: number | null) => (v === null || !Number.isFinite(v) ? "–" : `${v.toFixed(2)} %`);

export function CalibrationResultView({ result, cycle }: { result: CalibrationResult; cycle: string }) {
  const keys = result.parameters.map((p) => p.key);
  return (
    <section class="calibration-result" aria-labelledby="result-title" data-testid="calibration-result">
      <h2 id="result-title">Result</h2>
      <p>
        Cost {g(result.cost_before)} → <strong>{g(result.cost_after)}</strong> after {result.evaluations} evaluations · delay{" "}
        {(result.delay_s * 1e3).toFixed(0)} ms
      </p>
      <div class="table-scroll">
        <table class="list compact" data-testid="fitted-parameters">
          <thead>
            <tr>
              <th scope="col">Parameter</th>
              <th scope="col">Unit</th>
              <th scope="col">Initial</th>
              <th scope="col">Fitted</th>
              <th scope="col">95 % CI</th>
              <th scope="col">At bound</th>
            </tr>
          </thead>
          <tbody>
            {result.parameters.map((p) => (
              <tr key={p.key} data-param={p.key} class={p.at_bound ? "at-bound" : ""}>
                <td>{p.key}</td>
                <td>{prettyUnit(p.unit)}</td>
                <td class="num">{g(p.initial)}</td>
                <td class="num">
                  <strong>{g(p.fitted)}</strong>
                </td>
                <td class="num nowrap">{p.ci_low !== null && p.ci_high !== null ? `${g(p.ci_low)} … ${g(p.ci_high)}` : p.std !== null ? `± ${g(1.96 * p.std)}` : "–"}</td>
                <td>{p.at_bound ? <span class="badge warn" title="the fit ended at the parameter's bound: widen it or doubt it">at bound</span> : "no"}</td>
              </tr>
            ))}
          </tbody>
        </table>
      </div>
      <table class="list compact" data-testid="signal-residuals">
        <thead>
          <tr>
            <th scope="col">Signal</th>
            <th scope="col">Unit</th>
            <th scope="col">Weight</th>
            <th scope="col">RMS before [% of range]</th>
            <th scope="col">RMS after [% of range]</th>
          </tr>
        </thead>
        <tbody>
          {result.signals.map((s) => (
            <tr key={s.signal} data-signal={s.signal}>
              <td>{s.signal}</td>
              <td>{prettyUnit(s.unit)}</td>
              <td class="num">{g(s.weight)}</td>
              <td class="num">{pct(s.rms_before_pct)}</td>
              <td class="num">
                <strong>{pct(s.rms_after_pct)}</strong>
              </td>
            </tr>
          ))}
        </tbody>
      </table>
      {result.correlation.length > 1 ? (
        <details>
          <summary>Correlation of the fitted parameters</summary>
          <table class="list compact correlation">
            <thead>
              <tr>
                <th scope="col" />
                {keys.map((k) => (
                  <th key={k} scope="col" title={k}>
                    {k.split(".").at(-1)}
                  </th>
                ))}
              </tr>
            </thead>
            <tbody>
              {result.correlation.map((row, i) => (
                <tr key={keys[i] ?? i}>
                  <th scope="row" title={keys[i]}>
                    {keys[i]?.split(".").at(-1)}
                  </th>
                  {row.map((v, j) => (
                    <td key={j} class="num">
                      {v === null ? "–" : v.toFixed(2)}
                    </td>
                  ))}
                </tr>
              ))}
            </tbody>
          </table>
        </details>
      ) : null}
      {result.machine_written ? (
        <p data-testid="machine-written">
          Machine file written: <code>{result.machine_written}</code>{" "}
          <a
            class="button small"
            href={`/campaigns/new?machine=${encodeURIComponent(machineNameOf(result.machine_written))}&cycle=${encodeURIComponent(cycle)}`}
            onClick={onLinkClick}
            data-testid="use-machine"
          >
            New campaign with this machine
          </a>
        </p>
      ) : (
        <p class="hint">No machine file was written.</p>
      )}
    </section>
  );
}
