/**
 * Create or edit a campaign: a form built from the document's sections and the machine's
 * parameter declarations, a preview of the cycle's inputs, and the server's validation
 * messages shown at the field they name.
 */
import { useEffect, useMemo, useState } from "preact/hooks";
import { ApiError, placeFieldErrors } from "../api/errors";
import type { BenchPublic, CampaignDocument, CampaignPublic, CycleSummary, MachineDetail, MachineSummary } from "../api/types";
import { ErrorText } from "../components/ErrorText";
import { Field } from "../components/Field";
import { MachineOverrides } from "../components/MachineOverrides";
import { ALL_FIELDS, LIMIT_FIELDS, MAIN_FIELDS, buildDocument, extraLimits, newDocument, type Values, valuesOf } from "../forms/campaignForm";
import { CyclePreviewPlot } from "../plots/CyclePreviewPlot";
import { navigate, onLinkClick } from "../router";
import type { Session } from "../session";

interface Props {
  session: Session;
  id: number | null;
}

export function CampaignEditorPage({ session, id }: Props) {
  const api = session.api;
  const canEdit = session.can("engineer");
  const [row, setRow] = useState<CampaignPublic | null>(null);
  const [values, setValues] = useState<Values | null>(null);
  const [overrides, setOverrides] = useState<Values>({});
  const [extra, setExtra] = useState<Record<string, unknown>>({});
  const [machines, setMachines] = useState<MachineSummary[]>([]);
  const [cycles, setCycles] = useState<CycleSummary[]>([]);
  const [benches, setBenches] = useState<BenchPublic[]>([]);
  const [machine, setMachine] = useState<MachineDetail | null>(null);
  const [fieldErrors, setFieldErrors] = useState<Record<string, string>>({});
  const [general, setGeneral] = useState<string[]>([]);
  const [error, setError] = useState<unknown>(null);
  const [saved, setSaved] = useState("");
  const [busy, setBusy] = useState(false);

  const load = (doc: CampaignDocument) => {
    setValues(valuesOf(doc));
    setOverrides(Object.fromEntries(Object.entries(doc.machine_overrides ?? {}).map(([k, v]) => [k, String(v)])));
    setExtra(extraLimits(doc));
  };

  useEffect(() => {
    let stop = false;
    void (async () => {
      try {
        const [m, c, b] = await Promise.all([api.get("/api/machines"), api.get("/api/cycles"), api.get("/api/benches")]);
        if (stop) return;
        setMachines(m);
        setCycles(c);
        setBenches(b);
        if (id === null) {
          load(newDocument(m[0]?.name ?? "", c[0]?.name ?? "", b[0]?.name ?? ""));
        } else {
          const r = await api.get("/api/campaigns/{campaign_id}", { path: { campaign_id: id } });
          if (stop) return;
          setRow(r);
          load(r.document as unknown as CampaignDocument);
        }
      } catch (e) {
        if (!stop) setError(e);
      }
    })();
    return () => {
      stop = true;
    };
  }, [id]);

  const machineName = values?.["campaign.machine"] ?? "";
  useEffect(() => {
    if (!machineName) return;
    let stop = false;
    setMachine(null);
    api
      .get("/api/machines/{name}", { path: { name: machineName } })
      .then((m) => !stop && setMachine(m))
      .catch((e) => !stop && setError(e));
    return () => {
      stop = true;
    };
  }, [machineName]);

  const knownFields = useMemo(
    () => [...ALL_FIELDS.map((f) => f.path), ...(machine?.parameters ?? []).filter((p) => p.in_file).map((p) => `machine_overrides.${p.key}`)],
    [machine],
  );

  if (error && !values) return <main class="page"><ErrorText error={error} /></main>;
  if (!values) return <main class="page"><p>Loading…</p></main>;

  const hils = values["campaign.mode"] === "hils";
  const set = (path: string, v: string) => {
    setValues({ ...values, [path]: v });
    setSaved("");
  };
  const dynamicOptions: Record<string, string[]> = {
    "campaign.machine": machines.map((m) => m.name),
    "campaign.cycle": cycles.map((c) => c.name),
    "bench.name": benches.map((b) => b.name),
  };

  const save = async (ev: Event) => {
    ev.preventDefault();
    setError(null);
    setSaved("");
    const built = buildDocument(values, overrides, extra);
    if (!built.doc) {
      const placed = placeFieldErrors(built.errors, knownFields);
      setFieldErrors(placed.fields);
      setGeneral(placed.general);
      focusFirstError();
      return;
    }
    setBusy(true);
    try {
      const out =
        id === null
          ? await api.post("/api/campaigns", { body: built.doc })
          : await api.put("/api/campaigns/{campaign_id}", { path: { campaign_id: id }, body: built.doc });
      setFieldErrors({});
      setGeneral([]);
      setRow(out);
      setSaved(`Saved ${out.name}.`);
      if (id === null) navigate(`/campaigns/${out.id}?saved=1`, true);
    } catch (e) {
      if (e instanceof ApiError && Object.keys(e.fieldErrors).length) {
        const placed = placeFieldErrors(e.fieldErrors, knownFields);
        setFieldErrors(placed.fields);
        setGeneral(placed.general);
        focusFirstError();
      } else {
        setError(e);
      }
    } finally {
      setBusy(false);
    }
  };

  const duplicate = async () => {
    if (id === null) return;
    try {
      const copy = await api.post("/api/campaigns/{campaign_id}/duplicate", { path: { campaign_id: id }, body: {} });
      navigate(`/campaigns/${copy.id}`);
    } catch (e) {
      setError(e);
    }
  };

  const justSaved = new URLSearchParams(window.location.search).get("saved") === "1" && !saved && !Object.keys(fieldErrors).length;
  const fields = (list: typeof MAIN_FIELDS) =>
    list
      .filter((f) => hils || !f.hilsOnly)
      .map((f) => (
        <Field
          key={f.path}
          spec={f}
          value={values[f.path] ?? ""}
          error={fieldErrors[f.path]}
          options={dynamicOptions[f.path]}
          disabled={!canEdit || busy}
          onChange={set}
        />
      ));

  return (
    <main class="page editor">
      <div class="page-head">
        <h1>{id === null ? "New campaign" : `Campaign ${row?.name ?? id}`}</h1>
        <a href="/campaigns" onClick={onLinkClick}>
          All campaigns
        </a>
        {id !== null && canEdit ? (
          <button type="button" class="small" onClick={duplicate}>
            Duplicate
          </button>
        ) : null}
      </div>
      {!canEdit ? <p class="info">Read only: editing campaigns needs the engineer role.</p> : null}
      <form onSubmit={save} noValidate data-testid="campaign-form" aria-label="Campaign">
        <div class="form-cols">
          <div>
            <fieldset>
              <legend>Campaign and solver</legend>
              {fields(MAIN_FIELDS.filter((f) => !f.path.startsWith("bench.") && !f.path.startsWith("realtime.")))}
            </fieldset>
            {hils ? (
              <fieldset>
                <legend>Bench and real time</legend>
                {fields(MAIN_FIELDS.filter((f) => f.path.startsWith("bench.") || f.path.startsWith("realtime.")))}
              </fieldset>
            ) : null}
            {hils ? (
              <fieldset class="limits">
                <legend>Safety limits (empty: the supervisor's default)</legend>
                <div class="limit-grid">{fields(LIMIT_FIELDS)}</div>
              </fieldset>
            ) : null}
          </div>
          <div>
            <CyclePreviewPlot api={api} cycle={values["campaign.cycle"] ?? ""} />
            <MachineOverrides
              machine={machine}
              overrides={overrides}
              errors={fieldErrors}
              disabled={!canEdit || busy}
              onChange={(k, v) => {
                setOverrides({ ...overrides, [k]: v });
                setSaved("");
              }}
            />
          </div>
        </div>
        {general.length ? (
          <ul class="error" role="alert" data-testid="general-errors">
            {general.map((g) => (
              <li key={g}>{g}</li>
            ))}
          </ul>
        ) : null}
        {Object.keys(fieldErrors).length ? (
          <p class="error validation" role="alert" data-testid="form-invalid">
            The server refused the campaign: see the {Object.keys(fieldErrors).length === 1 ? "field" : "fields"} marked below
            their input ({Object.keys(fieldErrors).join(", ")}).
          </p>
        ) : null}
        <ErrorText error={error} />
        {saved || justSaved ? (
          <p class="info" role="status" data-testid="saved">
            {saved || "Saved."}
          </p>
        ) : null}
        {canEdit ? (
          <div class="buttons">
            <button type="submit" class="primary" disabled={busy} data-testid="save-campaign">
              {id === null ? "Create campaign" : "Save changes"}
            </button>
          </div>
        ) : null}
      </form>
    </main>
  );
}

function focusFirstError(): void {
  requestAnimationFrame(() => {
    const el = document.querySelector<HTMLElement>("[aria-invalid='true']");
    el?.focus();
  });
}
