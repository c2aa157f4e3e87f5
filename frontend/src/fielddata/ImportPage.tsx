/**
 * Import a measured log as a duty cycle (/cycles/import, engineers): upload the file (MF4, CSV
 * or Parquet, with its progress), read its channels, map them onto the cycle's inputs and the
 * measured outputs (or load the mapping from a TOML file; download it too), preview the
 * resampled cycle and reference (every server error at its field), and save it as a cycle.
 * `?upload=ID` keeps the uploaded log across a reload.
 */
import { useEffect, useMemo, useRef, useState } from "preact/hooks";
import { ApiError, placeFieldErrors } from "../api/errors";
import { ErrorText } from "../components/ErrorText";
import { navigate, onLinkClick } from "../router";
import type { Session } from "../session";
import { ChannelTable, formatBytes } from "./ChannelTable";
import type { CycleDetail } from "../api/types";
import { FieldDataApi, relativeFieldErrors, type UploadHandle, uploadLog } from "./fieldApi";
import { downloadText, formOfToml, mappingToml } from "./mappingFile";
import { guessMapping, type MappingForm, mappingFieldNames, mappingOf, newMappingForm } from "./mappingForm";
import { MappingEditor } from "./MappingEditor";
import { PreviewPanel } from "./PreviewPanel";
import { SaveCycle } from "./SaveCycle";
import type { ImportPreview, LogUpload } from "./types";
import "./fielddata.css";

const PREVIEW_POINTS = 1200;

const cycleNameOf = (filename: string) =>
  filename
    .replace(/\.[^.]+$/, "")
    .toLowerCase()
    .replace(/[^a-z0-9_-]+/g, "-")
    .replace(/^-+|-+$/g, "");

export function ImportPage({ session }: { session: Session }) {
  const fd = useMemo(() => new FieldDataApi(session.api), [session.api]);
  const uploadId = new URLSearchParams(window.location.search).get("upload");
  const [upload, setUpload] = useState<LogUpload | null>(null);
  const [progress, setProgress] = useState<{ sent: number; total: number } | null>(null);
  const [form, setForm] = useState<MappingForm>(newMappingForm);
  const [errors, setErrors] = useState<Record<string, string>>({}); // the mapping's, relative to it
  const [general, setGeneral] = useState<string[]>([]);
  const [error, setError] = useState<unknown>(null);
  const [preview, setPreview] = useState<ImportPreview | null>(null);
  const [busy, setBusy] = useState<"" | "preview" | "save">("");
  const [name, setName] = useState("");
  const [title, setTitle] = useState("");
  const [saved, setSaved] = useState<CycleDetail | null>(null);
  const handle = useRef<UploadHandle | null>(null);

  useEffect(() => {
    if (!uploadId || String(upload?.id) === uploadId) return;
    let stop = false;
    fd.getUpload(uploadId)
      .then((u) => {
        if (stop) return;
        setUpload(u);
        setForm((f) => guessMapping(f, u.channels, u.time_channel));
        setName((n) => n || cycleNameOf(u.filename));
      })
      .catch((e) => !stop && setError(e));
    return () => {
      stop = true;
    };
  }, [uploadId]);
  useEffect(() => () => handle.current?.abort(), []);

  const known = useMemo(() => mappingFieldNames(form), [form]);
  const edit = (f: MappingForm) => {
    setForm(f);
    setSaved(null);
  };
  /** Show a failed request's field errors at their inputs (the rest above the buttons). */
  const showFailure = (e: unknown, extra: string[] = []) => {
    if (e instanceof ApiError && Object.keys(e.fieldErrors).length) {
      const rel = relativeFieldErrors(e.fieldErrors, "mapping");
      const placed = placeFieldErrors(rel, [...extra, ...known]);
      setErrors(placed.fields);
      setGeneral(placed.general);
      setError(null);
    } else {
      setError(e);
    }
  };

  const start = (file: File) => {
    handle.current?.abort();
    setError(null);
    setPreview(null);
    setSaved(null);
    setProgress({ sent: 0, total: file.size });
    const h = uploadLog(file, (sent, total) => setProgress({ sent, total }), () => session.lost());
    handle.current = h;
    h.done
      .then((u) => {
        const guessed = guessMapping(newMappingForm(), u.channels, u.time_channel);
        setUpload(u); // with its guessed mapping at once: the form never shows without it
        setForm(guessed);
        setErrors({});
        setGeneral([]);
        setName(cycleNameOf(u.filename));
        navigate(`/cycles/import?upload=${encodeURIComponent(u.id)}`, true);
      })
      .catch((e) => {
        if (e instanceof DOMException && e.name === "AbortError") return;
        if (e instanceof ApiError && e.fieldErrors.filename) setError(new Error(`The file: ${e.fieldErrors.filename}`));
        else if (e instanceof ApiError && e.fieldErrors.body) setError(new Error(`The file's content: ${e.fieldErrors.body}`));
        else setError(e);
      })
      .finally(() => {
        if (handle.current === h) handle.current = null;
        setProgress(null);
      });
  };

  const built = () => {
    const { mapping, errors: own } = mappingOf(form);
    const placed = placeFieldErrors(own, known);
    setErrors(placed.fields);
    setGeneral(placed.general);
    return Object.keys(own).length ? null : mapping;
  };

  const runPreview = async () => {
    if (!upload) return;
    const mapping = built();
    if (!mapping) return;
    setBusy("preview");
    setError(null);
    try {
      setPreview(await fd.preview(String(upload.id), mapping, PREVIEW_POINTS));
    } catch (e) {
      setPreview(null);
      showFailure(e);
    } finally {
      setBusy("");
    }
  };

  const save = async () => {
    if (!upload) return;
    const mapping = built();
    if (!mapping) return;
    setBusy("save");
    setError(null);
    try {
      setSaved(await fd.save(String(upload.id), name.trim(), mapping, title.trim() || null));
    } catch (e) {
      showFailure(e, ["name", "title"]);
    } finally {
      setBusy("");
    }
  };

  const discard = async () => {
    if (!upload) return;
    try {
      await fd.deleteUpload(String(upload.id));
      setUpload(null);
      setPreview(null);
      setForm(newMappingForm());
      navigate("/cycles/import", true);
    } catch (e) {
      setError(e);
    }
  };

  const loadToml = async (file: File) => {
    try {
      edit(formOfToml(await file.text()));
      setErrors({});
      setGeneral([]);
    } catch (e) {
      setError(new Error(`${file.name}: ${e instanceof Error ? e.message : String(e)}`));
    }
  };

  const pct = progress && progress.total > 0 ? (100 * progress.sent) / progress.total : 0;
  return (
    <main class="page import-page">
      <div class="page-head">
        <h1>Import a measured log as a cycle</h1>
        <a href="/calibrations" onClick={onLinkClick}>
          Calibrations
        </a>
      </div>
      <section class="upload" aria-labelledby="upload-title">
        <h2 id="upload-title">The log</h2>
        <label class="file-input">
          MF4, CSV or Parquet file{" "}
          <input
            type="file"
            data-testid="log-file"
            accept=".mf4,.MF4,.mdf,.csv,.parquet,.pq"
            disabled={progress !== null}
            onChange={(e) => {
              const f = (e.target as HTMLInputElement).files?.[0];
              if (f) start(f);
            }}
          />
        </label>
        {progress ? (
          <p class="info" data-testid="upload-progress">
            <progress value={progress.sent} max={progress.total || 1} /> {pct.toFixed(0)} % of {formatBytes(progress.total)} sent
            {progress.sent >= progress.total ? " (the server reads the channels…)" : ""}{" "}
            <button type="button" class="small" onClick={() => handle.current?.abort()}>
              Cancel
            </button>
          </p>
        ) : null}
        {upload ? (
          <button type="button" class="small" data-testid="discard-upload" onClick={discard}>
            Discard this upload
          </button>
        ) : null}
      </section>
      <ErrorText error={error} />
      {upload ? (
        <>
          <ChannelTable upload={upload} />
          <section aria-labelledby="mapping-title">
            <div class="page-head">
              <h2 id="mapping-title">Mapping</h2>
              <button type="button" class="small" data-testid="download-mapping" onClick={() => downloadText(mappingToml(mappingOf(form).mapping), `${name || "mapping"}.mapping.toml`)}>
                Download mapping TOML
              </button>
              <label class="file-input small">
                Load mapping TOML{" "}
                <input
                  type="file"
                  accept=".toml"
                  data-testid="load-mapping"
                  onChange={(e) => {
                    const f = (e.target as HTMLInputElement).files?.[0];
                    if (f) void loadToml(f);
                  }}
                />
              </label>
            </div>
            <MappingEditor form={form} channels={upload.channels} timeChannel={upload.time_channel} errors={errors} disabled={busy !== ""} onChange={edit} />
          </section>
          {general.length ? (
            <ul class="error general-errors" role="alert" data-testid="general-errors">
              {general.map((g) => (
                <li key={g}>{g}</li>
              ))}
            </ul>
          ) : null}
          <p>
            <button type="button" data-testid="preview-import" disabled={busy !== ""} onClick={runPreview}>
              {busy === "preview" ? "Previewing…" : "Preview"}
            </button>
          </p>
          {preview ? <PreviewPanel preview={preview} /> : null}
          <SaveCycle
            name={name}
            title={title}
            errors={errors}
            busy={busy === "save"}
            disabled={busy === "preview"}
            saved={saved}
            onName={(v) => {
              setName(v);
              setSaved(null);
            }}
            onTitle={setTitle}
            onSave={save}
          />
        </>
      ) : !progress && !uploadId ? (
        <p class="hint">Choose a log: its channels appear here, then the mapping onto the cycle.</p>
      ) : null}
    </main>
  );
}
