/**
 * The field-data calls: measured-log import, a run against the measurement, calibration.
 *
 * The JSON routes go through the typed client (paths, parameters, bodies and answers from
 * schema.d.ts): same cookie, same errors (ApiError with fieldErrors), same session hooks. The
 * upload is an XMLHttpRequest, the one call that reports its progress (logs can be hundreds of MB).
 */
import type { ApiClient } from "../api/client";
import { buildUrl } from "../api/client";
import { ApiError, errorFrom, networkError } from "../api/errors";
import type { CycleDetail } from "../api/types";
import type {
  Calibration,
  CalibrationDocumentBody,
  CalibrationOverlay,
  CalibrationParameter,
  CalibrationSummary,
  ImportPreview,
  LogUpload,
  Mapping,
  MeasuredComparison,
} from "./types";

export class FieldDataApi {
  constructor(private readonly api: ApiClient) {}

  getUpload(id: string): Promise<LogUpload> {
    return this.api.get("/api/cycle-imports/{id}", { path: { id } });
  }
  async deleteUpload(id: string): Promise<void> {
    await this.api.delete("/api/cycle-imports/{id}", { path: { id } });
  }
  preview(id: string, mapping: Mapping, maxPoints = 1200, signal?: AbortSignal): Promise<ImportPreview> {
    return this.api.post("/api/cycle-imports/{id}/preview", {
      path: { id },
      body: { mapping, max_points: maxPoints },
      ...(signal ? { signal } : {}),
    });
  }
  save(id: string, name: string, mapping: Mapping, title: string | null): Promise<CycleDetail> {
    return this.api.post("/api/cycle-imports/{id}/save", { path: { id }, body: { name, mapping, title } });
  }
  cycle(name: string): Promise<CycleDetail> {
    return this.api.get("/api/cycles/{name}", { path: { name } });
  }
  measured(runId: string, signals: string[], maxPoints = 1000, signal?: AbortSignal): Promise<MeasuredComparison> {
    return this.api.get("/api/runs/{run_id}/measured", {
      path: { run_id: runId },
      query: { signals: signals.length ? signals.join(",") : null, max_points: maxPoints },
      ...(signal ? { signal } : {}),
    });
  }
  calibrationParameters(machine: string): Promise<CalibrationParameter[]> {
    return this.api.get("/api/calibration-parameters", { query: { machine } });
  }
  calibrations(): Promise<CalibrationSummary[]> {
    return this.api.get("/api/calibrations");
  }
  calibration(id: number): Promise<Calibration> {
    return this.api.get("/api/calibrations/{calibration_id}", { path: { calibration_id: id } });
  }
  createCalibration(document: CalibrationDocumentBody): Promise<Calibration> {
    return this.api.post("/api/calibrations", { body: { document } });
  }
  cancelCalibration(id: number): Promise<Calibration> {
    return this.api.post("/api/calibrations/{calibration_id}/cancel", { path: { calibration_id: id } });
  }
  overlay(id: number, maxPoints = 1200): Promise<CalibrationOverlay> {
    return this.api.get("/api/calibrations/{calibration_id}/overlay", { path: { calibration_id: id }, query: { max_points: maxPoints } });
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
