/**
 * The field-data calls: measured-log import, a run against the measurement, calibration.
 *
 * Their paths are not in schema.d.ts yet (the lead regenerates it when the backends merge), so
 * they go through the typed client's `request` with the types of ./types.ts: same cookie, same
 * errors (ApiError with fieldErrors), same session hooks. The upload is an XMLHttpRequest, the
 * one call that reports its progress (logs can be hundreds of MB).
 */
import type { ApiClient, Method } from "../api/client";
import { buildUrl } from "../api/client";
import { ApiError, errorFrom, networkError } from "../api/errors";
import type {
  Calibration,
  CalibrationDocument,
  CalibrationOverlay,
  CalibrationParameterInfo,
  CalibrationSummary,
  CycleProvenance,
  CycleReference,
  ImportPreview,
  LogUpload,
  Mapping,
  MeasuredComparison,
} from "./types";
import type { CycleDetail } from "../api/types";

type QueryValue = string | number | null | undefined | readonly (string | number)[];
interface RawOptions {
  path?: Record<string, string | number>;
  query?: Record<string, QueryValue>;
  body?: unknown;
  signal?: AbortSignal;
}
type RawRequest = (method: Method, path: string, opts?: RawOptions) => Promise<unknown>;

/** A cycle's detail with the `provenance` that the import adds (null: not measured). */
export type CycleWithProvenance = CycleDetail & { provenance?: CycleProvenance | null };

export class FieldDataApi {
  constructor(private readonly api: ApiClient) {}

  private call<T>(method: Method, path: string, opts?: RawOptions): Promise<T> {
    const request = this.api.request as unknown as RawRequest;
    return request.call(this.api, method, path, opts) as Promise<T>;
  }

  getUpload(id: string): Promise<LogUpload> {
    return this.call("get", "/api/cycle-imports/{id}", { path: { id } });
  }
  async deleteUpload(id: string): Promise<void> {
    await this.call("delete", "/api/cycle-imports/{id}", { path: { id } });
  }
  preview(id: string, mapping: Mapping, maxPoints = 1200, signal?: AbortSignal): Promise<ImportPreview> {
    return this.call("post", "/api/cycle-imports/{id}/preview", {
      path: { id },
      body: { mapping, max_points: maxPoints },
      ...(signal ? { signal } : {}),
    });
  }
  save(id: string, name: string, mapping: Mapping, title: string | null): Promise<CycleWithProvenance> {
    return this.call("post", "/api/cycle-imports/{id}/save", { path: { id }, body: { name, mapping, title } });
  }
  cycle(name: string): Promise<CycleWithProvenance> {
    return this.call("get", "/api/cycles/{name}", { path: { name } });
  }
  reference(name: string, maxPoints = 1000): Promise<CycleReference> {
    return this.call("get", "/api/cycles/{name}/reference", { path: { name }, query: { max_points: maxPoints } });
  }
  measured(runId: string, signals: string[], maxPoints = 1000, signal?: AbortSignal): Promise<MeasuredComparison> {
    return this.call("get", "/api/runs/{run_id}/measured", {
      path: { run_id: runId },
      query: { signals: signals.length ? signals : null, max_points: maxPoints },
      ...(signal ? { signal } : {}),
    });
  }
  calibrationParameters(machine: string): Promise<CalibrationParameterInfo[]> {
    return this.call("get", "/api/calibration-parameters", { query: { machine } });
  }
  calibrations(): Promise<CalibrationSummary[]> {
    return this.call("get", "/api/calibrations");
  }
  calibration(id: string | number): Promise<Calibration> {
    return this.call("get", "/api/calibrations/{id}", { path: { id } });
  }
  createCalibration(document: CalibrationDocument): Promise<Calibration> {
    return this.call("post", "/api/calibrations", { body: { document } });
  }
  async cancelCalibration(id: string | number): Promise<void> {
    await this.call("post", "/api/calibrations/{id}/cancel", { path: { id } });
  }
  overlay(id: string | number, maxPoints = 1200): Promise<CalibrationOverlay> {
    return this.call("get", "/api/calibrations/{id}/overlay", { path: { id }, query: { max_points: maxPoints } });
  }
}

export interface UploadHandle {
  done: Promise<LogUpload>;
  abort: () => void;
}

/**
 * POST /api/cycle-imports?filename=NAME with the file as the raw body, reporting the bytes sent
 * (`onProgress(sent, total)`). A failure is an ApiError like the client's (a 422 names `filename`
 * or `body`); `onUnauthorized` is told of a 401 (the session is gone).
 */
export function uploadLog(
  file: Blob & { name: string },
  onProgress: (sentBytes: number, totalBytes: number) => void,
  onUnauthorized?: (err: ApiError) => void,
): UploadHandle {
  const xhr = new XMLHttpRequest();
  const done = new Promise<LogUpload>((resolve, reject) => {
    xhr.open("POST", buildUrl("/api/cycle-imports", undefined, { filename: file.name }));
    xhr.withCredentials = true;
    xhr.setRequestHeader("Content-Type", "application/octet-stream");
    xhr.setRequestHeader("Accept", "application/json");
    xhr.upload.onprogress = (ev) => onProgress(ev.loaded, ev.lengthComputable ? ev.total : file.size);
    xhr.onerror = () => reject(networkError(new Error("the upload was interrupted")));
    xhr.onabort = () => reject(new DOMException("upload cancelled", "AbortError"));
    xhr.onload = () => {
      let body: unknown;
      try {
        body = xhr.responseText ? JSON.parse(xhr.responseText) : undefined;
      } catch {
        body = { detail: xhr.responseText };
      }
      if (xhr.status >= 200 && xhr.status < 300) {
        onProgress(file.size, file.size);
        resolve(body as LogUpload);
        return;
      }
      const err = errorFrom(xhr.status, body);
      if (err.kind === "unauthorized") onUnauthorized?.(err);
      reject(err);
    };
    xhr.send(file);
  });
  return { done, abort: () => xhr.abort() };
}

/**
 * A 4xx's field errors relative to the object a form edits: the server names them from the
 * request body (`mapping.inputs.x.unit` when only `loc` is given, `document.parameters.0.min`);
 * the form's inputs are named within it (`inputs.x.unit`, `parameters[0].min`).
 */
export function relativeFieldErrors(errors: Record<string, string>, prefix: string): Record<string, string> {
  const out: Record<string, string> = {};
  for (const [field, msg] of Object.entries(errors)) {
    let f = field.startsWith(`${prefix}.`) ? field.slice(prefix.length + 1) : field;
    f = f.replace(/\.(\d+)(?=\.|$)/g, "[$1]");
    out[f] = out[f] ? `${out[f]}; ${msg}` : msg;
  }
  return out;
}

/** Whether a failure means "this run's cycle has no measured reference" (not an error to show). */
export function isNoReference(e: unknown): boolean {
  return e instanceof ApiError && (e.kind === "not_found" || (e.kind === "validation" && "run_id" in e.fieldErrors));
}

export { ApiError };
