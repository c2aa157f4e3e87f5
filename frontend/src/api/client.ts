/**
 * A typed fetch client for the console's REST API. Every path, parameter, body and answer
 * type comes from `schema.d.ts`, which `npm run gen:api` generates from the server's OpenAPI
 * schema (`openapi.json`, dumped by scripts/dump_openapi.py): nothing here is hand-typed.
 *
 *   const run = await api.get("/api/runs/{run_id}", { path: { run_id } });
 *   await api.post("/api/campaigns", { body: doc });
 *
 * Authentication is the session cookie `hils_token` that login sets (same origin), so no
 * token is kept in script-readable storage. Failures are `ApiError`s (errors.ts); the hooks
 * tell the app about a lost session (401) and a lost or recovered server.
 */
import type { paths } from "./schema";
import { ApiError, errorFrom, networkError } from "./errors";

export type Method = "get" | "post" | "put" | "delete" | "patch";

export type PathsFor<M extends Method> = {
  [P in keyof paths]: paths[P][M] extends { responses: unknown } ? P : never;
}[keyof paths];

export type Op<P extends keyof paths, M extends Method> = Exclude<paths[P][M], undefined>;

type Json<R> = R extends { content: { "application/json": infer J } } ? J : undefined;
export type Success<O> = O extends { responses: infer R }
  ? R extends { 200: infer S }
    ? Json<S>
    : R extends { 201: infer S }
      ? Json<S>
      : R extends { 202: infer S }
        ? Json<S>
        : R extends { 204: unknown }
          ? undefined
          : unknown
  : never;

type Params<O> = O extends { parameters: infer X } ? X : object;
type PathOf<O> = Params<O> extends { path: infer X } ? X : never;
type QueryOf<O> = Params<O> extends { query?: infer X } ? X : never;
type ReqBody<O> = O extends { requestBody?: infer R } ? R : never;
type BodyOf<O> = [NonNullable<ReqBody<O>>] extends [never]
  ? never
  : NonNullable<ReqBody<O>> extends { content: { "application/json": infer B } }
    ? B
    : never;
type BodyRequired<O> = O extends { requestBody: unknown } ? true : false;
type IsNever<T> = [T] extends [never] ? true : false;
type Undef<T> = [T] extends [undefined] ? true : false;

export type Options<O> = (IsNever<PathOf<O>> extends true ? { path?: undefined } : { path: PathOf<O> }) &
  (IsNever<QueryOf<O>> extends true
    ? { query?: undefined }
    : Undef<QueryOf<O>> extends true
      ? { query?: undefined }
      : { query?: QueryOf<O> }) &
  (IsNever<BodyOf<O>> extends true
    ? { body?: undefined }
    : BodyRequired<O> extends true
      ? { body: BodyOf<O> }
      : { body?: BodyOf<O> }) & {
    signal?: AbortSignal;
    /** a 401 is the caller's to handle (the login form): no redirect to the login page */
    noAuthRedirect?: boolean;
  };

type Args<O> = object extends Options<O> ? [opts?: Options<O>] : [opts: Options<O>];

export interface ClientHooks {
  /** a request answered 401: the session is gone */
  onUnauthorized?: (err: ApiError) => void;
  /** the server stopped answering (network error, 502-504) or answered again */
  onServerReachable?: (reachable: boolean, err?: ApiError) => void;
}

type QueryValue = string | number | boolean | null | undefined | readonly (string | number)[];

/** `/api/runs/{run_id}/export` + {run_id} + {format: "csv"} -> "/api/runs/r1/export?format=csv" */
export function buildUrl(
  template: string,
  path?: Record<string, string | number> | undefined,
  query?: Record<string, QueryValue> | undefined,
): string {
  const url = template.replace(/\{(\w+)\}/g, (_, name: string) => {
    const v = path?.[name];
    if (v === undefined) throw new Error(`missing path parameter ${name} for ${template}`);
    return encodeURIComponent(String(v));
  });
  const qs = new URLSearchParams();
  for (const [k, v] of Object.entries(query ?? {})) {
    if (v === null || v === undefined || v === "") continue;
    qs.set(k, Array.isArray(v) ? v.join(",") : String(v));
  }
  const q = qs.toString();
  return q ? `${url}?${q}` : url;
}

export class ApiClient {
  constructor(
    private readonly hooks: ClientHooks = {},
    private readonly fetchFn: typeof fetch = (...a) => globalThis.fetch(...a),
    private readonly base = "",
  ) {}

  /** The URL of a GET path (a download link: the browser sends the cookie), typed by the path. */
  url<P extends PathsFor<"get">>(path: P, ...args: Args<Op<P, "get">>): string {
    const o = (args[0] ?? {}) as { path?: Record<string, string | number>; query?: Record<string, QueryValue> };
    return this.base + buildUrl(path, o.path, o.query);
  }

  async request<M extends Method, P extends PathsFor<M>>(
    method: M,
    path: P,
    opts: Options<Op<P, M>> | undefined,
  ): Promise<Success<Op<P, M>>> {
    const o = (opts ?? {}) as {
      path?: Record<string, string | number>;
      query?: Record<string, QueryValue>;
      body?: unknown;
      signal?: AbortSignal;
      noAuthRedirect?: boolean;
    };
    return (await this.send(method, buildUrl(path, o.path, o.query), o)) as Success<Op<P, M>>;
  }

  private async send(
    method: Method,
    url: string,
    o: { body?: unknown; signal?: AbortSignal; noAuthRedirect?: boolean },
  ): Promise<unknown> {
    const init: RequestInit = {
      method: method.toUpperCase(),
      credentials: "same-origin",
      headers: { Accept: "application/json" },
    };
    if (o.signal) init.signal = o.signal;
    if (o.body !== undefined) {
      init.body = JSON.stringify(o.body);
      init.headers = { ...init.headers, "Content-Type": "application/json" };
    }
    let res: Response;
    try {
      res = await this.fetchFn(this.base + url, init);
    } catch (cause) {
      if (cause instanceof DOMException && cause.name === "AbortError") throw cause;
      const err = networkError(cause);
      this.hooks.onServerReachable?.(false, err);
      throw err;
    }
    const body = await readBody(res);
    if (res.ok) {
      this.hooks.onServerReachable?.(true);
      return body;
    }
    const err = errorFrom(res.status, body);
    if (err.kind === "unavailable" && res.status !== 503) {
      this.hooks.onServerReachable?.(false, err); // a proxy without its upstream
    } else {
      this.hooks.onServerReachable?.(true);
    }
    if (err.kind === "unauthorized" && !o.noAuthRedirect) this.hooks.onUnauthorized?.(err);
    throw err;
  }

  get<P extends PathsFor<"get">>(path: P, ...args: Args<Op<P, "get">>) {
    return this.request("get", path, args[0] as Options<Op<P, "get">>);
  }
  post<P extends PathsFor<"post">>(path: P, ...args: Args<Op<P, "post">>) {
    return this.request("post", path, args[0] as Options<Op<P, "post">>);
  }
  put<P extends PathsFor<"put">>(path: P, ...args: Args<Op<P, "put">>) {
    return this.request("put", path, args[0] as Options<Op<P, "put">>);
  }
  patch<P extends PathsFor<"patch">>(path: P, ...args: Args<Op<P, "patch">>) {
    return this.request("patch", path, args[0] as Options<Op<P, "patch">>);
  }
  delete<P extends PathsFor<"delete">>(path: P, ...args: Args<Op<P, "delete">>) {
    return this.request("delete", path, args[0] as Options<Op<P, "delete">>);
  }
}

async function readBody(res: Response): Promise<unknown> {
  if (res.status === 204) return undefined;
  const type = res.headers.get("content-type") ?? "";
  const text = await res.text();
  if (!text) return undefined;
  if (type.includes("json")) {
    try {
      return JSON.parse(text);
    } catch {
      return { detail: text };
    }
  }
  return { detail: text };
}

export { ApiError };
