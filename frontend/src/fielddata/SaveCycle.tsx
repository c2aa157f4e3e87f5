/**
 * Save the previewed import as a cycle (its name and title; a taken or invalid name comes back
 * at the name field), then the links onward: a campaign with this cycle, a calibration against
 * its measurement.
 */
import { TextField } from "../components/TextField";
import { onLinkClick } from "../router";
import { CycleProvenanceView } from "./CycleProvenance";
import type { CycleDetail } from "../api/types";

interface Props {
  name: string;
  title: string;
  errors: Record<string, string>;
  busy: boolean;
  disabled: boolean;
  saved: CycleDetail | null;
  onName: (v: string) => void;
  onTitle: (v: string) => void;
  onSave: () => void;
}

export function SaveCycle({ name, title, errors, busy, disabled, saved, onName, onTitle, onSave }: Props) {
  return (
    <section class="save-cycle" aria-labelledby="save-title">
      <h2 id="save-title">Save as a cycle</h2>
      <div class="mapping-grid">
        <TextField name="name" label="Cycle name" value={name} error={errors.name} hint="letters, digits, - and _" disabled={disabled || busy} onInput={onName} />
        <TextField name="title" label="Title" value={title} error={errors.title} placeholder="from the file name" disabled={disabled || busy} onInput={onTitle} />
      </div>
      <button type="button" class="primary" data-testid="save-cycle" disabled={disabled || busy || !name.trim()} onClick={onSave}>
        {busy ? "Saving…" : "Save cycle"}
      </button>
      {saved ? (
        <div class="saved-cycle" data-testid="saved-cycle" data-cycle={saved.name}>
          <p class="ok" role="status">
            Saved as cycle <strong>{saved.name}</strong> ({saved.duration_s.toFixed(1)} s).
          </p>
          <CycleProvenanceView provenance={saved.provenance ?? null} />
          <p>
            <a class="button small" href={`/campaigns/new?cycle=${encodeURIComponent(saved.name)}`} onClick={onLinkClick} data-testid="new-campaign-with-cycle">
              New campaign with this cycle
            </a>{" "}
            <a class="button small" href={`/calibrations/new?cycle=${encodeURIComponent(saved.name)}`} onClick={onLinkClick} data-testid="calibrate-with-cycle">
              Calibrate against this measurement
            </a>
          </p>
        </div>
      ) : null}
    </section>
  );
}
