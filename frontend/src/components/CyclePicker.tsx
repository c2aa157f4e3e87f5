/**
 * The campaign's duty cycle: a select of the shipped cycles (GET /api/cycles), the chosen one's
 * title, duration, swing angle and peak motor speed target, where a measured one came from, the
 * preview plot of its inputs, and (for editors) the way to import a measured log as a cycle.
 */
import type { ApiClient } from "../api/client";
import type { CycleSummary } from "../api/types";
import type { FieldSpec } from "../forms/campaignForm";
import { CycleProvenanceFor } from "../fielddata/CycleProvenance";
import { CyclePreviewPlot } from "../plots/CyclePreviewPlot";
import { onLinkClick } from "../router";
import { Field } from "./Field";

interface Props {
  api: ApiClient;
  spec: FieldSpec;
  cycles: CycleSummary[];
  value: string;
  error?: string | undefined;
  disabled: boolean;
  onChange: (path: string, value: string) => void;
}

const fmt = (x: number, digits: number) => x.toFixed(digits);

export function CyclePicker({ api, spec, cycles, value, error, disabled, onChange }: Props) {
  const chosen = cycles.find((c) => c.name === value);
  return (
    <fieldset class="cycle-picker" data-testid="cycle-picker">
      <legend>Duty cycle</legend>
      <Field spec={spec} value={value} error={error} options={cycles.map((c) => c.name)} disabled={disabled} onChange={onChange} />
      {chosen ? (
        <p class="cycle-facts" data-testid="cycle-facts">
          <strong>{chosen.title}</strong>
          <span data-testid="cycle-duration">duration {fmt(chosen.duration_s, 1)} s</span>
          <span data-testid="cycle-swing">
            swing {chosen.swing_angle_deg != null ? `${fmt(chosen.swing_angle_deg, 0)}°` : "–"}
          </span>
          <span>peak motor speed target {fmt(chosen.peak_motor_speed_rad_per_s, 1)} rad/s</span>
        </p>
      ) : null}
      <CycleProvenanceFor api={api} cycle={value} />
      {!disabled ? (
        <p class="hint">
          <a href="/cycles/import" onClick={onLinkClick} data-testid="import-log-link">
            Import a measured log as a cycle…
          </a>
        </p>
      ) : null}
      <CyclePreviewPlot api={api} cycle={value} />
    </fieldset>
  );
}
