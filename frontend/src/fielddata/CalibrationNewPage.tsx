/**
 * A new calibration (/calibrations/new, engineers): the machine, a measured cycle (only cycles
 * with a measured reference: `reference_signals` of GET /api/cycles; the chosen one's detail
 * for its provenance and the machine its mapping names), the parameters to fit (from the machine's declarations, range and
 * start prefilled), the compared signals (the cycle's reference signals, with weights), window,
 * time step, method, evaluation budget and delay; the server's errors at their fields
 * (`parameters[0].min`, `calibration.cycle`, a 409 "a run or study is running" at the form).
 * `?cycle=NAME` preselects a cycle (the import page's link).
 */
import { useEffect, useMemo, useState } from "preact/hooks";
import { ApiError } from "../api/errors";
import type { CycleDetail, CycleSummary, MachineSummary } from "../api/types";
import { ErrorText } from "../components/ErrorText";
import { TextField } from "../components/TextField";
import { navigate, onLinkClick } from "../router";
import type { Session } from "../session";
import { CalibrationParameters } from "./CalibrationParameters";
import {
  type CalibrationForm,
  calibrationDocumentOf,
  calibrationFieldNames,
  newCalibrationForm,
  placeCalibrationErrors,
  signalIndexes,
  signalRowsOf,
} from "./calibrationForm";
import { CycleProvenanceView } from "./CycleProvenance";
import { FieldDataApi, relativeFieldErrors } from "./fieldApi";
import { DEFAULT_MACHINE } from "./mappingForm";
import { readToml } from "./mappingToml";
import type { CalibrationParameter } from "./types";
import "./fielddata.css";

/** The machine a measured cycle was mapped for (its mapping's [machine] name), else the default one. */
function machineOfCycle(cycle: CycleDetail | null, machines: string[]): string {
  let named = "";
  try {
    const m = readToml(cycle?.provenance?.mapping ?? "").machine;
    named = typeof m === "object" && !Array.isArray(m) && typeof m.name === "string" ? m.name : "";
  } catch {
    /* an unreadable mapping names no machine */
  }
  return [named, DEFAULT_MACHINE].find((n) => machines.includes(n)) ?? machines[0] ?? "";
}

export function CalibrationNewPage({ session }: { session: Session }) {
  const fd = useMemo(() => new FieldDataApi(session.api), [session.api]);
  const wanted = new URLSearchParams(window.location.search).get("cycle") ?? "";
  const [form, setForm] = useState<CalibrationForm>(() => newCalibrationForm("", wanted));
  const [machines, setMachines] = useState<MachineSummary[]>([]);
  const [cycles, setCycles] = useState<CycleSummary[] | null>(null); // the measured ones
  const [chosen, setChosen] = useState<CycleDetail | null>(null); // the chosen cycle's detail
  const [infos, setInfos] = useState<CalibrationParameter[]>([]);
  const [errors, setErrors] = useState<Record<string, string>>({});
  const [general, setGeneral] = useState<string[]>([]);
  const [error, setError] = useState<unknown>(null);
  const [busy, setBusy] = useState(false);

  useEffect(() => {
    let stop = false;
    void (async () => {
      try {
        const [ms, cs] = await Promise.all([session.api.get("/api/machines"), session.api.get("/api/cycles")]);
        const measured = cs.filter((c) => (c.reference_signals ?? []).length > 0);
        const cycle = measured.find((c) => c.name === wanted) ?? measured[0];
        // the chosen cycle's detail: the machine its mapping was made for (else the default one)
        const detail = cycle ? await fd.cycle(cycle.name).catch(() => null) : null;
        if (stop) return;
        setMachines(ms);
        setCycles(measured);
        setChosen(detail);
        setForm((f) => ({
          ...f,
          machine: f.machine || machineOfCycle(detail, ms.map((m) => m.name)),
          cycle: cycle?.name ?? "",
          signals: signalRowsOf(cycle?.reference_signals ?? []),
          name: f.name || (cycle ? `${cycle.name}-calibration` : ""),
        }));
      } catch (e) {
        if (!stop) setError(e);
      }
    })();
    return () => {
      stop = true;
    };
  }, []);

  useEffect(() => {
    if (!form.machine) return;
    let stop = false;
    fd.calibrationParameters(form.machine)
      .then((p) => {
        if (stop) return;
        setInfos(p);
        setForm((f) => ({ ...f, parameters: f.parameters.filter((r) => p.some((x) => x.key === r.key)) }));
      })
      .catch((e) => !stop && setError(e));
    return () => {
      stop = true;
    };
  }, [form.machine]);

  useEffect(() => {
    if (!cycles || !form.cycle || chosen?.name === form.cycle) return; // the first one comes with the list
    let stop = false;
    setChosen(null);
    fd.cycle(form.cycle)
      .then((d) => !stop && setChosen(d))
      .catch(() => {}); // the provenance is not shown; the form works without it
    return () => {
      stop = true;
    };
  }, [form.cycle, cycles]);

  const chosenCycle = chosen?.name === form.cycle ? chosen : null;
  const known = useMemo(() => calibrationFieldNames(form), [form]);
  const set = (patch: Partial<CalibrationForm>) => setForm({ ...form, ...patch });
  const indexes = signalIndexes(form.signals);

  const submit = async () => {
    const { document, errors: own } = calibrationDocumentOf(form);
    const placedOwn = placeCalibrationErrors(own, known);
    setErrors(placedOwn.fields);
    setGeneral(placedOwn.general);
    setError(null);
    if (Object.keys(own).length) return;
    setBusy(true);
    try {
      const cal = await fd.createCalibration(document);
      navigate(`/calibrations/${encodeURIComponent(String(cal.id))}`);
    } catch (e) {
      if (e instanceof ApiError && Object.keys(e.fieldErrors).length) {
        const placed = placeCalibrationErrors(relativeFieldErrors(e.fieldErrors, "document"), known);
        setErrors(placed.fields);
        setGeneral(placed.general);
      } else setError(e);
    } finally {
      setBusy(false);
    }
  };

  const f = (path: string) => errors[path];
  return (
    <main class="page calibration-new">
      <div class="page-head">
        <h1>New calibration</h1>
        <a href="/calibrations" onClick={onLinkClick}>
          All calibrations
        </a>
      </div>
      <ErrorText error={error} />
      {cycles && !cycles.length ? (
        <p class="info" data-testid="no-measured-cycles">
          No cycle has a measured reference yet: <a href="/cycles/import" onClick={onLinkClick}>import a measured log</a> first.
        </p>
      ) : null}
      <fieldset>
        <legend>Calibration</legend>
        <div class="mapping-grid">
          <TextField name="calibration.name" label="Name" value={form.name} error={f("calibration.name")} disabled={busy} onInput={(v) => set({ name: v })} />
          <TextField name="calibration.machine" label="Machine" type="select" value={form.machine} error={f("calibration.machine")} disabled={busy} onInput={(v) => set({ machine: v, parameters: [] })}>
            {machines.map((m) => (
              <option key={m.name} value={m.name}>
                {m.name}
              </option>
            ))}
          </TextField>
          <TextField
            name="calibration.cycle"
            label="Measured cycle"
            type="select"
            value={form.cycle}
            error={f("calibration.cycle")}
            disabled={busy}
            onInput={(v) => set({ cycle: v, signals: signalRowsOf(cycles?.find((c) => c.name === v)?.reference_signals ?? []) })}
          >
            {(cycles ?? []).map((c) => (
              <option key={c.name} value={c.name}>
                {c.name}
              </option>
            ))}
          </TextField>
        </div>
        {chosenCycle ? <CycleProvenanceView provenance={chosenCycle.provenance ?? null} /> : null}
        <div class="mapping-grid">
          <TextField name="calibration.window_s[0]" label="Window start [s]" value={form.window_start_s} placeholder="cycle start" error={f("calibration.window_s[0]")} disabled={busy} onInput={(v) => set({ window_start_s: v })} />
          <TextField name="calibration.window_s[1]" label="Window end [s]" value={form.window_end_s} placeholder="cycle end" error={f("calibration.window_s[1]")} disabled={busy} onInput={(v) => set({ window_end_s: v })} />
          <TextField name="calibration.dt_s" label="Time step [s]" value={form.dt_s} placeholder="default" error={f("calibration.dt_s")} disabled={busy} onInput={(v) => set({ dt_s: v })} />
          <TextField name="calibration.method" label="Method" type="select" value={form.method} error={f("calibration.method")} disabled={busy} onInput={(v) => set({ method: v as CalibrationForm["method"] })}>
            <option value="">default</option>
            <option value="least_squares">least squares (local, from the initial values)</option>
            <option value="differential_evolution">differential evolution (global, within the bounds)</option>
          </TextField>
          <TextField name="calibration.max_evaluations" label="Max evaluations" value={form.max_evaluations} placeholder="default" error={f("calibration.max_evaluations")} disabled={busy} onInput={(v) => set({ max_evaluations: v })} />
          <TextField name="calibration.delay" label="Delay" type="select" value={form.delay} error={form.delay === "estimate" ? f("calibration.delay") : undefined} disabled={busy} onInput={(v) => set({ delay: v as CalibrationForm["delay"] })}>
            <option value="estimate">estimate it (cross-correlation)</option>
            <option value="fixed">fixed [s]</option>
          </TextField>
          {form.delay === "fixed" ? (
            <TextField name="calibration.delay_s" label="Fixed delay [s]" value={form.delay_s} error={f("calibration.delay")} disabled={busy} onInput={(v) => set({ delay_s: v })} />
          ) : null}
        </div>
      </fieldset>
      <CalibrationParameters rows={form.parameters} infos={infos} errors={errors} disabled={busy} onChange={(parameters) => set({ parameters })} />
      <fieldset>
        <legend>Compared signals (the cycle's measured reference)</legend>
        {form.signals.map((s, i) => {
          const k = indexes[i];
          const p = k === null || k === undefined ? "" : `signals[${k}]`;
          return (
            <div class="mapping-row" key={s.name} data-testid="cal-signal-row">
              <label class="inline">
                <input type="checkbox" checked={s.use} disabled={busy} onChange={() => set({ signals: form.signals.map((x, j) => (j === i ? { ...x, use: !x.use } : x)) })} /> {s.name}
              </label>
              {p && errors[`${p}.name`] ? (
                <span class="field-error" role="alert" data-field-error={`${p}.name`}>
                  {errors[`${p}.name`]}
                </span>
              ) : null}
              {s.use ? (
                <TextField name={`${p}.weight`} label="Weight" value={s.weight} placeholder="1" error={f(`${p}.weight`)} disabled={busy} onInput={(v) => set({ signals: form.signals.map((x, j) => (j === i ? { ...x, weight: v } : x)) })} />
              ) : null}
            </div>
          );
        })}
        {!form.signals.length ? <p class="hint">The signals come with the chosen measured cycle.</p> : null}
      </fieldset>
      {general.length ? (
        <ul class="error general-errors" role="alert" data-testid="general-errors">
          {general.map((g) => (
            <li key={g}>{g}</li>
          ))}
        </ul>
      ) : null}
      <button type="button" class="primary" data-testid="start-calibration" disabled={busy || !form.cycle} onClick={submit}>
        {busy ? "Starting…" : "Start calibration"}
      </button>
    </main>
  );
}
