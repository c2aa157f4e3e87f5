/**
 * One study (/studies/:id) or a new one (/studies/new): the form (campaign, design and the
 * fields it needs, a parameter row per varied parameter built from the campaign's declared
 * parameters, the outputs), the point count as it is typed, save (the server's 422s at their
 * fields), run / resume / run fresh / cancel, the live progress (the live store, else a poll
 * of the study every 2 s while it runs) and, once points exist, the results.
 */
import { useEffect, useMemo, useRef, useState } from "preact/hooks";
import { ApiError, placeFieldErrors } from "../api/errors";
import { StudiesApi } from "../api/studies";
import type { CampaignPublic, StudyParameterInfo, StudyPublic } from "../api/types";
import { ErrorText } from "../components/ErrorText";
import { visibleErrors } from "../forms/bounds";
import type { LiveStore } from "../live/store";
import { useObservable } from "../observable";
import { navigate, onLinkClick } from "../router";
import type { Session } from "../session";
import { ParameterRow } from "./ParameterRow";
import { StudyBasics } from "./StudyBasics";
import { StudyOutputs } from "./StudyOutputs";
import { StudyProgressBar, StudyStateBadge } from "./StudyProgress";
import { StudyResults } from "./StudyResults";
import { StudyRunControls } from "./StudyRunControls";
import { StudyVersions } from "./StudyVersions";
import {
  type StudyForm,
  flatForm,
  formOf,
  knownFields,
  newForm,
  newParamRow,
  fieldTitle,
  pointCount,
  renameStudyErrors,
} from "./studyForm";
import { buildStudy } from "./studyBuild";
import { ACTIVE_STATES, progressOf } from "./studyProgress";
import "../forms/campaignForm.css";
import "./studies.css";

const POLL_MS = 2000;
const ENDED = new Set(["completed", "cancelled", "failed", "interrupted"]);

interface Props {
  session: Session;
  store: LiveStore;
  id: number | null;
}

export function StudyPage({ session, store, id }: Props) {
  useObservable(store);
  const api = session.api;
  const studies = useMemo(() => new StudiesApi(api), [api]);
  const canEdit = session.can("engineer");
  const [study, setStudy] = useState<StudyPublic | null>(null);
  const [form, setForm] = useState<StudyForm | null>(null);
  const [campaigns, setCampaigns] = useState<CampaignPublic[]>([]);
  const [infos, setInfos] = useState<StudyParameterInfo[]>([]);
  const [infosError, setInfosError] = useState<unknown>(null);
  const [serverErrors, setServerErrors] = useState<Record<string, string>>({});
  const [sent, setSent] = useState<Record<string, string>>({}); // the form as last sent (server errors stay until changed)
  const [stored, setStored] = useState<Record<string, string>>({}); // the form of the stored study (unsaved changes)
  const [error, setError] = useState<unknown>(null);
  const [runError, setRunError] = useState<unknown>(null);
  const [saved, setSaved] = useState("");
  const [busy, setBusy] = useState(false);
  const loadedId = useRef<number | null | undefined>(undefined);

  const show = (s: StudyPublic) => {
    setStudy(s);
    const f = formOf(s.document);
    setForm(f);
    setSent(flatForm(f));
    setStored(flatForm(f));
  };

  useEffect(() => {
    if (id !== null && loadedId.current === id) return;
    let stop = false;
    void (async () => {
      try {
        const c = await api.get("/api/campaigns");
        if (stop) return;
        setCampaigns(c);
        if (id === null) {
          const f = newForm(c[0]?.name ?? "");
          setForm(f);
          setSent(flatForm(f));
        } else {
          const s = await studies.get(id);
          if (stop) return;
          show(s);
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

  const campaign = form?.campaign ?? "";
  useEffect(() => {
    if (!campaign) return;
    let stop = false;
    setInfosError(null);
    studies
      .parameters(campaign)
      .then((p) => !stop && setInfos(p))
      .catch((e) => {
        if (stop) return;
        setInfos([]);
        setInfosError(e);
      });
    return () => {
      stop = true;
    };
  }, [campaign]);

  // progress: the live store's entry, else the study polled every 2 s while it runs
  const live = id !== null ? store.study(id) : null;
  const liveState = live?.state;
  const active = study !== null && ACTIVE_STATES.has(study.state);
  useEffect(() => {
    if (id === null || !study) return;
    if (liveState !== undefined && liveState !== study.state) void refresh(); // started or ended
  }, [liveState]);
  useEffect(() => {
    if (id === null || !active || live) return;
    const t = setInterval(() => void refresh(), POLL_MS);
    return () => clearInterval(t);
  }, [id, active, live === null]);

  const refresh = async () => {
    if (id === null) return;
    try {
      const s = await studies.get(id);
      setStudy(s); // the form keeps what is typed
    } catch (e) {
      setRunError(e);
    }
  };

  if (error && !form) return <main class="page"><ErrorText error={error} /></main>;
  if (!form) return <main class="page"><p>Loading…</p></main>;

  const built = buildStudy(form, infos);
  const known = knownFields(form);
  const current = flatForm(form);
  const dirty = id === null || JSON.stringify(current) !== JSON.stringify(stored);
  const placed = placeFieldErrors(visibleErrors(serverErrors, built.errors, current, sent), known);
  const errors = placed.fields;
  const count = pointCount(form);
  const disabled = !canEdit || busy || active;
  const set = (patch: Partial<StudyForm>) => {
    setForm({ ...form, ...patch });
    setSaved("");
  };
  const progress = study ? progressOf(study, live) : null;

  const save = async (ev: Event) => {
    ev.preventDefault();
    setError(null);
    setSaved("");
    setSent(current);
    if (!built.doc) {
      setServerErrors(built.errors);
      focusFirstError();
      return;
    }
    setBusy(true);
    try {
      const out = id === null || !study ? await studies.create(built.doc) : await studies.update(id, built.doc, study.version);
      setServerErrors({});
      show(out);
      setSaved(`Saved ${out.name} (version ${out.version}, ${out.points} points).`);
      loadedId.current = out.id;
      if (id === null) navigate(`/studies/${out.id}`, true);
    } catch (e) {
      if (e instanceof ApiError && Object.keys(e.fieldErrors).length) {
        setServerErrors(renameStudyErrors(e.fieldErrors));
        focusFirstError();
      } else {
        setError(e);
      }
    } finally {
      setBusy(false);
    }
  };

  const run = async (fresh: boolean) => {
    if (id === null) return;
    setRunError(null);
    setBusy(true);
    try {
      setStudy(await studies.run(id, fresh));
    } catch (e) {
      setRunError(e);
    } finally {
      setBusy(false);
    }
  };
  const cancel = async () => {
    if (id === null) return;
    setRunError(null);
    try {
      await studies.cancel(id);
      await refresh();
    } catch (e) {
      setRunError(e);
    }
  };

  const errorCount = Object.keys(errors).length;
  return (
    <main class="page editor study-page">
      <div class="page-head">
        <h1>{id === null ? "New study" : `Study ${study?.name ?? id}`}</h1>
        <a href="/studies" onClick={onLinkClick}>
          All studies
        </a>
        {study ? <StudyStateBadge state={progress?.state ?? study.state} /> : null}
        {study ? <span class="sub">version {study.version}{study.created_by ? ` · by ${study.created_by}` : ""}</span> : null}
      </div>
      {!canEdit ? <p class="info">Read only: defining and running studies needs the engineer role.</p> : null}
      {active && canEdit ? <p class="info">The study runs: its definition is locked until it ends or is cancelled.</p> : null}
      <form onSubmit={save} noValidate data-testid="study-form" aria-label="Study">
        <div class="form-cols">
          <StudyBasics
            form={form}
            campaigns={campaigns}
            errors={errors}
            disabled={disabled}
            count={count}
            serverCount={study && !dirty ? study.points : null}
            onChange={set}
          />
          <StudyOutputs form={form} errors={errors} disabled={disabled} onChange={set} />
        </div>
        <fieldset class="study-params" data-field="parameters">
          <legend>Parameters ({form.params.length})</legend>
          <ErrorText error={infosError} />
          {errors.parameters ? (
            <p class="field-error" role="alert" data-field-error="parameters">
              {errors.parameters}
            </p>
          ) : null}
          {form.params.map((row, i) => (
            <ParameterRow
              key={i}
              index={i}
              row={row}
              design={form.design}
              infos={infos}
              taken={form.params.filter((_, j) => j !== i).map((p) => p.key)}
              errors={errors}
              disabled={disabled}
              onChange={(r) => set({ params: form.params.map((p, j) => (j === i ? r : p)) })}
              onRemove={() => set({ params: form.params.filter((_, j) => j !== i) })}
            />
          ))}
          {!disabled ? (
            <button type="button" class="small" onClick={() => set({ params: [...form.params, newParamRow()] })} data-testid="add-param">
              Add parameter
            </button>
          ) : null}
        </fieldset>
        {placed.general.length ? (
          <ul class="error" role="alert" data-testid="general-errors">
            {placed.general.map((g) => (
              <li key={g}>{g}</li>
            ))}
          </ul>
        ) : null}
        {errorCount ? (
          <p class="error validation" role="alert" data-testid="form-invalid">
            {errorCount === 1 ? "1 field needs" : `${errorCount} fields need`} a change, each marked at its input ({Object.keys(errors)
              .map((f) => fieldTitle(f, form))
              .join(", ")}).
          </p>
        ) : null}
        <ErrorText error={error} />
        {saved ? (
          <p class="info" role="status" data-testid="saved">
            {saved}
          </p>
        ) : null}
        {canEdit && !active ? (
          <div class="buttons">
            <button type="submit" class="primary" disabled={busy || !dirty} data-testid="save-study">
              {id === null ? "Create study" : "Save changes"}
            </button>
          </div>
        ) : null}
      </form>
      {study ? <StudyVersions studies={studies} studyId={study.id} version={study.version} /> : null}
      {study && progress ? (
        <section class="study-run-section" aria-labelledby="study-run-title">
          <h2 id="study-run-title">Run</h2>
          <StudyProgressBar p={progress} />
          {study.error ? (
            <p class="error" role="alert" data-testid="study-error">
              {study.error}
            </p>
          ) : null}
          {canEdit ? <StudyRunControls progress={progress} dirty={dirty} busy={busy} onRun={(f) => void run(f)} onCancel={() => void cancel()} /> : null}
          <ErrorText error={runError} />
        </section>
      ) : null}
      {study && progress && (progress.done + progress.failed > 0 || ENDED.has(progress.state)) ? (
        <StudyResults session={session} studies={studies} study={study} refreshKey={`${progress.state}:${progress.done}:${progress.failed}`} canEdit={canEdit} />
      ) : null}
    </main>
  );
}

function focusFirstError(): void {
  requestAnimationFrame(() => {
    const el = document.querySelector<HTMLElement>("[aria-invalid='true']");
    el?.focus();
  });
}
