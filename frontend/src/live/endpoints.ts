/**
 * Where the browser's live socket connects: the live gateways the console announces
 * (`GET /api/live/endpoints`) and, last, the console's own `/api/live`.
 *
 * One connection cycle: start at a random gateway (spreading the viewers over them), then the
 * next ones in the list's order, then the fallback. A console that answers no list (an older
 * server: 404, or no answer) means the fallback only; the list is asked again every cycle.
 */
import type { LiveEndpoints, LiveFormat } from "./frameTypes";

/** The console's own live socket (the endpoints' fallback when the console names none). */
export const FALLBACK_PATH = "/api/live";
export const FALLBACK_NAME = "console";
export const ENDPOINTS_PATH = "/api/live/endpoints";

/** One place to connect to: a name to show and an absolute ws(s):// URL without a query. */
export interface Candidate {
  name: string;
  url: string;
}

export interface Loc {
  protocol: string;
  host: string;
}

/** "/api/live" or "http://h/api/live" -> "ws://h/api/live" (wss on an https page); ws(s) kept. */
export function toWsUrl(url: string, loc: Loc): string {
  if (/^wss?:\/\//i.test(url)) return url;
  if (/^https?:\/\//i.test(url)) return url.replace(/^http/i, "ws");
  const scheme = loc.protocol === "https:" ? "wss:" : "ws:";
  return `${scheme}//${loc.host}${url.startsWith("/") ? "" : "/"}${url}`;
}

/**
 * The order of one cycle: the gateways from a random start, then the fallback (the list's
 * `fallback`, else `fallbackUrl`).
 */
export function connectOrder(
  list: LiveEndpoints | null,
  fallbackUrl: string,
  loc: Loc,
  random: () => number = Math.random,
): Candidate[] {
  const gateways = (list?.endpoints ?? []).filter((e) => typeof e.url === "string" && e.url !== "");
  const first = gateways.length ? Math.min(gateways.length - 1, Math.floor(random() * gateways.length)) : 0;
  const order = gateways.map((_, i) => gateways[(first + i) % gateways.length]!);
  const fallback = { name: FALLBACK_NAME, url: toWsUrl(list?.fallback || fallbackUrl, loc) };
  const out = order.map((e) => ({ name: e.name || e.url, url: toWsUrl(e.url, loc) }));
  if (!out.some((c) => c.url === fallback.url)) out.push(fallback);
  return out;
}

/** What the URL of a connection asks (the same as every subscribe message). */
export interface StreamQuery {
  format: LiveFormat;
  signals: readonly string[] | null;
  maxSamplesPerS: number | null;
}

/** `url?format=binary&max_samples_per_s=120&signals=a,b` (a URL's own query kept). */
export function withQuery(url: string, q: StreamQuery): string {
  const parts = [`format=${q.format}`];
  if (q.maxSamplesPerS !== null) parts.push(`max_samples_per_s=${q.maxSamplesPerS}`);
  if (q.signals !== null) parts.push(`signals=${q.signals.map(encodeURIComponent).join(",")}`);
  return `${url}${url.includes("?") ? "&" : "?"}${parts.join("&")}`;
}

function isEndpoints(v: unknown): v is LiveEndpoints {
  const o = v as LiveEndpoints | null;
  return (
    typeof o === "object" &&
    o !== null &&
    Array.isArray(o.endpoints) &&
    o.endpoints.every((e) => typeof e === "object" && e !== null && typeof e.url === "string") &&
    (o.fallback === undefined || typeof o.fallback === "string")
  );
}

export type FetchLike = (url: string, init: { credentials: "same-origin"; headers: Record<string, string> }) => Promise<{
  ok: boolean;
  status: number;
  json(): Promise<unknown>;
}>;

/**
 * The console's list of live gateways (any logged-in user may read it), or null when it has
 * none to say: an older console (404), an error, no answer. Never throws.
 */
export async function fetchEndpoints(fetchFn: FetchLike = (u, i) => fetch(u, i)): Promise<LiveEndpoints | null> {
  try {
    const res = await fetchFn(ENDPOINTS_PATH, { credentials: "same-origin", headers: { Accept: "application/json" } });
    if (!res.ok) return null;
    const body = await res.json();
    return isEndpoints(body) ? { endpoints: body.endpoints, fallback: body.fallback || FALLBACK_PATH } : null;
  } catch {
    return null;
  }
}
