/** The study's name, campaign and design with the fields it needs, and its point count as typed. */
import type { CampaignPublic } from "../api/types";
import { StudyInput } from "./StudyInput";
import { DESIGNS, type StudyDesign, type StudyForm, isSampled, samplesLabel } from "./studyForm";

interface Props {
  form: StudyForm;
  campaigns: CampaignPublic[];
  errors: Record<string, string>;
  disabled: boolean;
  count: number | null; // the design's points as typed
  serverCount: number | null; // the stored study's (null: unsaved changes or new)
  onChange: (patch: Partial<StudyForm>) => void;
}

export function StudyBasics({ form, campaigns, errors, disabled, count, serverCount, onChange: set }: Props) {
  return (
          <fieldset>
            <legend>Study</legend>
            <StudyInput field="study.name" label="Name" value={form.name} onInput={(v) => set({ name: v })} error={errors["study.name"]} disabled={disabled} testId="study-name" note="letters, digits, . - _ ; unique" />
            <StudyInput field="study.description" label="Description" wide value={form.description} onInput={(v) => set({ description: v })} error={errors["study.description"]} disabled={disabled} testId="study-description" />
            <StudyInput field="study.campaign" label="Campaign" select value={form.campaign} onInput={(v) => set({ campaign: v })} error={errors["study.campaign"]} disabled={disabled} testId="study-campaign">
              {!campaigns.some((c) => c.name === form.campaign) ? <option value={form.campaign}>{form.campaign || "(choose)"}</option> : null}
              {campaigns.map((c) => (
                <option key={c.id} value={c.name}>
                  {c.name} ({c.mode}, {c.machine})
                </option>
              ))}
            </StudyInput>
            <StudyInput field="space.design" label="Design" select value={form.design} onInput={(v) => set({ design: v as StudyDesign })} error={errors["space.design"]} disabled={disabled} testId="study-design">
              {DESIGNS.map((d) => (
                <option key={d.value} value={d.value}>
                  {d.label}
                </option>
              ))}
            </StudyInput>
            {isSampled(form.design) ? (
              <StudyInput field="space.samples" label={samplesLabel(form.design)} value={form.samples} onInput={(v) => set({ samples: v })} error={errors["space.samples"]} disabled={disabled} testId="study-samples" />
            ) : null}
            <StudyInput field="space.seed" label="Seed" value={form.seed} onInput={(v) => set({ seed: v })} error={errors["space.seed"]} disabled={disabled} testId="study-seed" note={isSampled(form.design) ? "the same seed draws the same points" : "kept for the sampled designs"} />
            <p class="study-count" data-testid="study-points" aria-live="polite">
              {count === null ? "Points: – (the inputs do not tell yet)" : `Points: ${count}`}
              {serverCount !== null && serverCount !== count ? ` (server: ${serverCount})` : ""}
            </p>
          </fieldset>
  );
}
