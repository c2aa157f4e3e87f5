/**
 * Create or edit a campaign: a form built from the document's sections and the machine's
 * parameter declarations, each number with its declared default and range beside it, a cycle
 * picker with the preview of the cycle's inputs, and every validation message at the field it
 * names (the browser's check as soon as a value is out of range, the server's after a save:
 * all of them at once).
 */
import { useEffect, useMemo, useRef, useState } from "preact/hooks";
import { ApiError, placeFieldErrors } from "../api/errors";
import type { BenchPublic, CampaignDocument, CampaignPublic, CycleSummary, MachineDetail, MachineSummary } from "../api/types";
import { CyclePicker } from "../components/CyclePicker";
import { ErrorText } from "../components/ErrorText";
import { Field } from "../components/Field";
import { MachineOverrides } from "../components/MachineOverrides";
import { SequenceEditor } from "../components/SequenceEditor";
import { checkBounds, type FieldBoundPublic, formBounds, visibleErrors } from "../forms/bounds";
import { ALL_FIELDS, LIMIT_FIELDS, MAIN_FIELDS, buildDocument, extraLimits, newDocument, type Values, valuesOf } from "../forms/campaignForm";
import { type SequenceModel, buildSequence, flatSequence, sequenceFieldNames, sequenceOf } from "../forms/sequenceForm";
import "../forms/campaignForm.css";
import { navigate, onLinkClick } from "../router";
import type { Session } from "../session";

const CYCLE_FIELD = MAIN_FIELDS.find((f) => f.path === "campaign.cycle")!;

/** The form's values, overrides and sequence as one map of dotted fields (to tell what changed). */
const flat = (values: Values, overrides: Values, seq: SequenceModel): Values => ({
  ...values,
  ...Object.fromEntries(Object.entries(overrides).map(([k, v]) => [`machine_overrides.${k}`, v])),
  ...flatSequence(seq),
});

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
  const [seq, setSeq] = useState<SequenceModel>({ settable: [], steps: [], assessments: [] });
  const [machines, setMachines] = useState<MachineSummary[]>([]);
  const [cycles, setCycles] = useState<CycleSummary[]>([]);
  const [benches, setBenches] = useState<BenchPublic[]>([]);
  const [fieldBounds, setFieldBounds] = useState<FieldBoundPublic[]>([]);
  const [sent, setSent] = useState<Values>({});
  const [machine, setMachine] = useState<MachineDetail | null>(null);
  const [serverErrors, setServerErrors] = useState<Record<string, string>>({});
  const [clientGeneral, setClientGeneral] = useState<string[]>([]);
  const [error, setError] = useState<unknown>(null);
  const [saved, setSaved] = useState("");
  const [busy, setBusy] = useState(false);
  // the campaign the form shows: a campaign created here is not fetched again on navigating to
  // its page (a reload there would overwrite what is typed meanwhile)
  const loadedId = useRef<number | null | undefined>(undefined);

  const load = (doc: CampaignDocument) => {
    const v = valuesOf(doc);
    const o = Object.fromEntries(Object.entries(doc.machine_overrides ?? {}).map(([k, x]) => [k, String(x)]));
    setValues(v);
    setOverrides(o);
    const s = sequenceOf(doc as unknown as Record<string, unknown>);
    setExtra(extraLimits(doc));
    setSeq(s);
    setSent(flat(v, o, s));
  };

  useEffect(() => {
    if (id !== null && loadedId.current === id) return;
    let stop = false;
    void (async () => {
      try {
        const [m, c, b, fb] = await Promise.all([
          api.get("/api/machines"),
          api.get("/api/cycles"),
          api.get("/api/benches"),
          api.get("/api/campaigns/field-bounds"),
        ]);
        if (stop) return;
        setMachines(m);
        setCycles(c);
        setBenches(b);
        setFieldBounds(fb);
        if (id === null) {
          // `?cycle=` / `?machine=`: a new campaign on an imported cycle or a calibrated machine
          const q = new URLSearchParams(window.location.search);
          const pick = <T extends { name: string }>(list: T[], wanted: string | null) => (list.find((x) => x.name === wanted) ?? list[0])?.name ?? "";
          load(newDocument(pick(m, q.get("machine")), pick(c, q.get("cycle")), b[0]?.name ?? ""));
        } else {
          const r = await api.get("/api/campaigns/{campaign_id}", { path: { campaign_id: id } });
          if (stop) return;
          setRow(r);
          load(r.document as unknown as CampaignDocument);
        }
        loadedId.current = id;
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
    () => [
      ...ALL_FIELDS.map((f) => f.path),
      ...(machine?.parameters ?? []).filter((p) => p.in_file).map((p) => `machine_overrides.${p.key}`),
      ...sequenceFieldNames(seq),
    ],
    [machine, seq],
  );

  const mode = values?.["campaign.mode"] ?? "simulation";
  const benchName = values?.["bench.name"] ?? "";
  const bounds = useMemo(
    () => formBounds(fieldBounds, benches.find((b) => b.name === benchName), mode),
    [fieldBounds, benches, benchName, mode],
  );

  if (error && !values) return <main class="page"><ErrorText error={error} /></main>;
  if (!values) return <main class="page"><p>Loading…</p></main>;

  const hils = mode === "hils";
  const isTest = seq.steps.length > 0 || seq.assessments.length > 0;
  const limitValues = Object.fromEntries(LIMIT_FIELDS.map((f) => [f.path, values[f.path] ?? ""]));
  const limitDefaults = Object.fromEntries(LIMIT_FIELDS.map((f) => [f.path, bounds[f.path]?.default]));
  const browserErrors = checkBounds(values, overrides, bounds, machine?.parameters ?? []);
  const placed = placeFieldErrors(visibleErrors(serverErrors, browserErrors, flat(values, overrides, seq), sent), knownFields);
  const fieldErrors = placed.fields;
  const general = [...clientGeneral, ...placed.general];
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
    const builtSeq = buildSequence(seq);
    setSent(flat(values, overrides, seq));
    if (!built.doc || Object.keys(builtSeq.errors).length) {
      // text that is not a number cannot be sent: its messages, with the browser's range checks
      setServerErrors({ ...checkBounds(values, overrides, bounds, machine?.parameters ?? []), ...built.errors, ...builtSeq.errors });
      setClientGeneral([]);
      focusFirstError();
      return;
    }
    // a value out of its declared range is still sent: the server reports it together with
    // every other mistake (the rules between fields included), all at once
    const body: CampaignDocument = { ...built.doc, ...builtSeq.parts };
    setBusy(true);
    try {
      const out =
        id === null
          ? await api.post("/api/campaigns", { body })
          : await api.put("/api/campaigns/{campaign_id}", { path: { campaign_id: id }, body });
      setServerErrors({});
      setClientGeneral([]);
      setRow(out);
      setSaved(`Saved ${out.name}.`);
      load(out.document as unknown as CampaignDocument); // the stored document (defaults filled in)
      loadedId.current = out.id;
      if (id === null) navigate(`/campaigns/${out.id}?saved=1`, true);
    } catch (e) {
      if (e instanceof ApiError && Object.keys(e.fieldErrors).length) {
        setServerErrors(e.fieldErrors);
        setClientGeneral([]);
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
      .filter((f) => (hils || !f.hilsOnly || (isTest && f.path.startsWith("limits."))) && f.path !== CYCLE_FIELD.path)
      .map((f) => (
        <Field
          key={f.path}
          spec={f}
          value={values[f.path] ?? ""}
          error={fieldErrors[f.path]}
          options={dynamicOptions[f.path]}
          disabled={!canEdit || busy}
          bound={bounds[f.path]}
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
        {id !== null ? (
          <a href={`/campaigns/${id}/history`} onClick={onLinkClick} data-testid="campaign-history">
            History
          </a>
        ) : null}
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
            {hils || isTest ? (
              <fieldset class="limits" data-testid="limits">
                <legend>Safety limits (empty: the supervisor's default on {benchName})</legend>
                <p class="hint limit-note">
                  Defaults and bounds come from the bench file: a campaign can only tighten them.
                  {isTest
                    ? " The one limit spec: the supervisor trips on these levels, the plots draw them, and an assessment with a limit bound is judged against them."
                    : ""}
                </p>
                <div class="limit-grid">{fields(LIMIT_FIELDS)}</div>
              </fieldset>
            ) : null}
          </div>
          <div>
            <CyclePicker
              api={api}
              spec={CYCLE_FIELD}
              cycles={cycles}
              value={values[CYCLE_FIELD.path] ?? ""}
              error={fieldErrors[CYCLE_FIELD.path]}
              disabled={!canEdit || busy}
              onChange={set}
            />
            <SequenceEditor
              model={seq}
              onChange={(m) => {
                setSeq(m);
                setSaved("");
              }}
              errors={fieldErrors}
              disabled={!canEdit || busy}
              cycles={cycles.map((c) => c.name)}
              parameters={(machine?.parameters ?? []).map((p) => p.key)}
              limitValues={limitValues}
              limitDefaults={limitDefaults}
              campaignCycle={values[CYCLE_FIELD.path] ?? ""}
            />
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
            {Object.keys(fieldErrors).length === 1 ? "1 field needs" : `${Object.keys(fieldErrors).length} fields need`} a
            change, each marked below its input ({Object.keys(fieldErrors).join(", ")}).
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
