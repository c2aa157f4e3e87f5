/**
 * Errors of the REST API as the console handles them.
 *
 * The server's error bodies (hils.app.core.errors): `{"detail": "text"}` for 401/403/404/409/503,
 * `{"detail": [{"loc": [...], "field": "solver.dt_s", "msg": "...", "type": "..."}]}` for 422
 * (and for 409 on a taken campaign name). `fieldErrors` maps each dotted field to its message so
 * a form can show it at the input named that field.
 */
export type ErrorKind =
  | "unauthorized" // 401: not logged in or the session expired -> login page
  | "forbidden" // 403: the role may not do this
  | "not_found" // 404
  | "conflict" // 409: e.g. a HILS run is already active
  | "validation" // 422: fieldErrors names the fields
  | "unavailable" // 502/503/504: the server (or a part of it) is down
  | "server" // other 5xx
  | "network" // no answer at all: the server is unreachable
  | "other";

export interface FieldDetail {
  loc?: (string | number)[];
  field?: string;
  msg?: string;
  type?: string;
}

export class ApiError extends Error {
  readonly status: number;
  readonly kind: ErrorKind;
  readonly fieldErrors: Record<string, string>;
  readonly detail: unknown;

  constructor(status: number, kind: ErrorKind, message: string, fieldErrors = {}, detail?: unknown) {
    super(message);
    this.name = "ApiError";
    this.status = status;
    this.kind = kind;
    this.fieldErrors = fieldErrors;
    this.detail = detail;
  }
}

export function kindOf(status: number): ErrorKind {
  if (status === 0) return "network";
  if (status === 401) return "unauthorized";
  if (status === 403) return "forbidden";
  if (status === 404) return "not_found";
  if (status === 409) return "conflict";
  if (status === 422) return "validation";
  if (status === 502 || status === 503 || status === 504) return "unavailable";
  if (status >= 500) return "server";
  return "other";
}

const LOCATIONS = new Set(["body", "query", "path", "header", "cookie"]);

/** The dotted field of one 422 item: its `field`, else its `loc` without the location. */
export function fieldOf(item: FieldDetail): string {
  if (item.field) return item.field;
  const loc = [...(item.loc ?? [])];
  if (loc.length && LOCATIONS.has(String(loc[0]))) loc.shift();
  return loc.map(String).join(".") || "form";
}

/** `{field: message}` of a 422 (or field-naming 409) body; several messages are joined. */
export function fieldErrorsOf(body: unknown): Record<string, string> {
  const out: Record<string, string> = {};
  const detail = (body as { detail?: unknown } | null)?.detail;
  if (!Array.isArray(detail)) return out;
  for (const item of detail as FieldDetail[]) {
    const f = fieldOf(item);
    const msg = item.msg ?? "invalid";
    out[f] = out[f] ? `${out[f]}; ${msg}` : msg;
  }
  return out;
}

const DEFAULT_MESSAGES: Record<ErrorKind, string> = {
  unauthorized: "Not logged in, or the session expired: log in again.",
  forbidden: "Your role may not do this.",
  not_found: "Not found.",
  conflict: "Conflict with the current state.",
  validation: "Some fields are invalid.",
  unavailable: "The server is unavailable; retrying.",
  server: "The server failed (the error is in its log).",
  network: "The server cannot be reached; retrying.",
  other: "The request failed.",
};

/** An `ApiError` from a status and a parsed JSON body (or null). */
export function errorFrom(status: number, body: unknown): ApiError {
  const kind = kindOf(status);
  const fields = fieldErrorsOf(body);
  const detail = (body as { detail?: unknown } | null)?.detail;
  let message: string;
  if (typeof detail === "string" && detail) {
    message = detail;
  } else if (Object.keys(fields).length) {
    message = Object.entries(fields)
      .map(([f, m]) => `${f}: ${m}`)
      .join("\n");
  } else {
    message = DEFAULT_MESSAGES[kind];
  }
  if (kind === "forbidden" && typeof detail === "string") message = `Not allowed: ${detail}`;
  return new ApiError(status, kind, message, fields, detail);
}

export function networkError(cause: unknown): ApiError {
  const why = cause instanceof Error ? cause.message : String(cause);
  return new ApiError(0, "network", `The server cannot be reached (${why}).`);
}

/**
 * Sort field errors onto a form's inputs (`known`: the dotted names of its inputs). An error
 * on an exact input goes there; one more specific than any input goes to the nearest input
 * above it ("limits.motor_speed.trip_rad_per_s" -> "limits.motor_speed" when only that
 * exists); one naming a whole section goes to the section's first input; the rest is general.
 */
export function placeFieldErrors(
  errors: Record<string, string>,
  known: readonly string[],
): { fields: Record<string, string>; general: string[] } {
  const fields: Record<string, string> = {};
  const general: string[] = [];
  const add = (f: string, m: string) => {
    fields[f] = fields[f] ? `${fields[f]}; ${m}` : m;
  };
  for (const [field, msg] of Object.entries(errors)) {
    if (known.includes(field)) {
      add(field, msg);
      continue;
    }
    const above = known
      .filter((k) => field.startsWith(`${k}.`))
      .sort((a, b) => b.length - a.length)[0];
    if (above) {
      add(above, `${field.slice(above.length + 1)}: ${msg}`);
      continue;
    }
    const below = known.find((k) => k.startsWith(`${field}.`));
    if (below) {
      add(below, msg);
      continue;
    }
    general.push(`${field}: ${msg}`);
  }
  return { fields, general };
}
