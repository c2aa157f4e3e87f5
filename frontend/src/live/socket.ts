/**
 * The live link: one WebSocket to a live gateway or the console's `/api/live`, that
 * reconnects by itself.
 *
 * Where: one cycle of candidates (endpoints.ts): the gateways of `GET /api/live/endpoints`
 * from a random one, then the fallback `/api/live`. A close, an error or a silent connection
 * moves to the next candidate after `initialMs`; once the cycle is used up, a new cycle (the
 * list asked again) after a backoff doubling from `initialMs` to `maxMs` (reset once a
 * connection has delivered a message). Without `discover` the cycle is `url` alone.
 *
 * States: connecting -> open; a close or an error -> lost, then the next attempt; no message
 * for `staleMs` (the server sends a state heartbeat every second) counts as lost too, so a
 * half-open connection is noticed. Close code 4401 (login required) -> unauthorized, no retry.
 * The socket authenticates with the session cookie the login set (a gateway on another port
 * of the same host gets it too).
 *
 * What: `format` "binary" (the default) asks binary batch frames (binaryFrame.ts decodes
 * them; the control messages stay JSON text, and a server that sends JSON batches is read as
 * well); `max_samples_per_s` is this viewer's decimation (sampling.ts), re-sent debounced when
 * it changes. Both go in the URL's query and in every subscribe message.
 */
import { decodeBatchFrame } from "./binaryFrame";
import { type Candidate, connectOrder, FALLBACK_NAME, type Loc, withQuery } from "./endpoints";
import type { LiveEndpoints, LiveFormat, StreamMessage, StreamSubscribe } from "./frameTypes";
import { CLOSE_UNAUTHENTICATED } from "./messages";

export type LinkState = "idle" | "connecting" | "open" | "lost" | "unauthorized" | "closed";

export interface LinkInfo {
  state: LinkState;
  attempt: number; // reconnection attempts since the last good connection
  retryInMs: number | null;
  reason: string;
  endpoint?: string; // name of the endpoint in use or being tried ("gateway-1", "console")
  url?: string; // its URL (without the query)
}

/** What came over the socket (counts since the socket was made) and what it asks. */
export interface StreamStats {
  maxSamplesPerS: number | null; // the decimation asked now [1/s] (null: the server's default)
  textMessages: number;
  binaryFrames: number;
  badFrames: number; // binary frames that did not follow the layout (dropped)
  lastFrameError: string;
}

export interface WebSocketLike {
  onopen: ((ev: unknown) => void) | null;
  onclose: ((ev: { code: number; reason: string }) => void) | null;
  onerror: ((ev: unknown) => void) | null;
  onmessage: ((ev: { data: unknown }) => void) | null;
  readyState: number;
  binaryType?: string;
  send(data: string): void;
  close(code?: number, reason?: string): void;
}

export interface Timers {
  setTimeout(fn: () => void, ms: number): unknown;
  clearTimeout(id: unknown): void;
  now(): number;
}

export interface LiveSocketOptions {
  url: string; // the console's own live socket: the fallback, and the only one without `discover`
  signals: readonly string[] | null;
  onMessage: (msg: StreamMessage) => void;
  onLink?: (info: LinkInfo) => void;
  onUnauthorized?: () => void;
  createSocket?: (url: string) => WebSocketLike;
  timers?: Timers;
  initialMs?: number;
  maxMs?: number;
  staleMs?: number;
  /** The console's list of gateways, asked at the start of each cycle (null: none). */
  discover?: () => Promise<LiveEndpoints | null>;
  location?: Loc; // resolves relative endpoint URLs (default: the page's)
  random?: () => number; // picks the first gateway of a cycle (default Math.random)
  format?: LiveFormat; // default "binary"
  maxSamplesPerS?: number | null; // initial decimation (null: the server's samples_per_s)
  debounceMs?: number; // a new max_samples_per_s is sent after it held this long (default 300)
  discoverTimeoutMs?: number; // a list not answered within this is none this cycle (default 3000)
}

const OPEN = 1;

export function liveUrl(loc: { protocol: string; host: string } = window.location): string {
  const scheme = loc.protocol === "https:" ? "wss:" : "ws:";
  return `${scheme}//${loc.host}/api/live`;
}

const defaultTimers: Timers = {
  setTimeout: (fn, ms) => globalThis.setTimeout(fn, ms),
  clearTimeout: (id) => globalThis.clearTimeout(id as ReturnType<typeof setTimeout>),
  now: () => Date.now(),
};

export class LiveSocket {
  private ws: WebSocketLike | null = null;
  private readonly timers: Timers;
  private readonly initialMs: number;
  private readonly maxMs: number;
  private readonly staleMs: number;
  private retryTimer: unknown = null;
  private staleTimer: unknown = null;
  private delayMs: number;
  private attempt = 0;
  private stopped = true;
  private signals: readonly string[] | null;
  private readonly format: LiveFormat;
  private maxSamplesPerS: number | null;
  private pendingRate: number | null = null;
  private rateTimer: unknown = null;
  private cycle: Candidate[] = [];
  private cycleIndex = 0;
  private known: LiveEndpoints | null = null; // the last list the console answered
  private discovery = 0; // generation of the list asked (a stop or a newer ask drops the answer)
  info: LinkInfo = { state: "idle", attempt: 0, retryInMs: null, reason: "" };
  lastMessageAt: number | null = null;
  readonly stats: StreamStats = { maxSamplesPerS: null, textMessages: 0, binaryFrames: 0, badFrames: 0, lastFrameError: "" };

  constructor(private readonly opts: LiveSocketOptions) {
    this.timers = opts.timers ?? defaultTimers;
    this.initialMs = opts.initialMs ?? 500;
    this.maxMs = opts.maxMs ?? 5000;
    this.staleMs = opts.staleMs ?? 4000;
    this.delayMs = this.initialMs;
    this.signals = opts.signals;
    this.format = opts.format ?? "binary";
    this.maxSamplesPerS = this.stats.maxSamplesPerS = opts.maxSamplesPerS ?? null;
  }

  /** The endpoint of the connection in use or being tried (null: none yet). */
  get endpoint(): Candidate | null {
    return this.cycle[this.cycleIndex] ?? null;
  }

  start(): void {
    if (!this.stopped) return;
    this.stopped = false;
    this.newCycle();
  }

  stop(): void {
    this.stopped = true;
    this.discovery++;
    this.clearTimers();
    if (this.rateTimer !== null) this.timers.clearTimeout(this.rateTimer);
    this.rateTimer = null;
    const ws = this.ws;
    this.ws = null;
    if (ws) {
      ws.onclose = ws.onerror = ws.onmessage = ws.onopen = null;
      ws.close(1000, "leaving");
    }
    this.setLink("closed", "stopped");
  }

  /** Drop this connection and everything queued on it, and connect again at once (the page
   * fell behind the stream: the server starts the new connection from the present). */
  reconnectNow(reason: string): void {
    if (this.stopped) return;
    const ws = this.ws;
    this.ws = null;
    this.clearTimers();
    if (ws) {
      ws.onclose = ws.onerror = ws.onmessage = ws.onopen = null;
      try {
        ws.close(4000, reason.slice(0, 120));
      } catch {
        /* already closed */
      }
    }
    this.connect();
  }

  /** Choose the signals the server sends (null: its defaults). */
  subscribe(signals: readonly string[] | null): void {
    this.signals = signals;
    this.sendSubscribe();
  }

  /**
   * This viewer's decimation (sampling.ts; null: the server's default): sent once it has held
   * for `debounceMs` (a window being resized sends one subscribe, not one per frame).
   */
  setMaxSamplesPerS(v: number | null): void {
    if (this.rateTimer !== null && v === this.pendingRate) return; // already waiting to send it
    if (this.rateTimer !== null) this.timers.clearTimeout(this.rateTimer);
    this.rateTimer = null;
    if (v === this.maxSamplesPerS) return;
    this.pendingRate = v;
    this.rateTimer = this.timers.setTimeout(() => {
      this.rateTimer = null;
      this.maxSamplesPerS = this.stats.maxSamplesPerS = this.pendingRate;
      this.sendSubscribe();
    }, this.opts.debounceMs ?? 300);
  }

  private subscribeMessage(): StreamSubscribe {
    const signals = this.signals === null ? null : [...this.signals];
    return { type: "subscribe", signals, format: this.format, max_samples_per_s: this.maxSamplesPerS };
  }

  private sendSubscribe(): void {
    if (this.ws && this.ws.readyState === OPEN) this.ws.send(JSON.stringify(this.subscribeMessage()));
  }

  private setLink(state: LinkState, reason: string, retryInMs: number | null = null): void {
    const at = this.endpoint;
    this.info = { state, attempt: this.attempt, retryInMs, reason, endpoint: at?.name ?? "", url: at?.url ?? "" };
    this.opts.onLink?.(this.info);
  }

  /** A new cycle of candidates: the console's list asked again (or `url` alone). */
  private newCycle(): void {
    this.retryTimer = null;
    if (this.stopped) return;
    this.cycleIndex = 0;
    const discover = this.opts.discover;
    if (!discover) {
      this.cycle = [{ name: FALLBACK_NAME, url: this.opts.url }];
      this.connect();
      return;
    }
    const generation = ++this.discovery;
    this.cycle = [];
    this.setLink("connecting", "asking the console for the live gateways");
    let giveUp: unknown = null;
    const late = new Promise<null>((resolve) => {
      giveUp = this.timers.setTimeout(() => resolve(null), this.opts.discoverTimeoutMs ?? 3000);
    });
    void Promise.race([discover().catch(() => null), late])
      .then((list) => {
        this.timers.clearTimeout(giveUp);
        if (this.stopped || generation !== this.discovery) return;
        if (list) this.known = list;
        const loc = this.opts.location ?? window.location;
        this.cycle = connectOrder(this.known, this.opts.url, loc, this.opts.random);
        this.connect();
      });
  }

  private clearTimers(): void {
    if (this.retryTimer !== null) this.timers.clearTimeout(this.retryTimer);
    if (this.staleTimer !== null) this.timers.clearTimeout(this.staleTimer);
    this.retryTimer = this.staleTimer = null;
  }

  private armStale(): void {
    if (this.staleTimer !== null) this.timers.clearTimeout(this.staleTimer);
    this.staleTimer = this.timers.setTimeout(() => {
      this.staleTimer = null;
      this.drop(`no data for ${this.staleMs / 1000} s`);
    }, this.staleMs);
  }

  private connect(): void {
    this.retryTimer = null;
    if (this.stopped) return;
    const at = this.endpoint;
    if (!at) {
      this.newCycle();
      return;
    }
    this.setLink("connecting", this.attempt ? `attempt ${this.attempt + 1}` : "");
    const url = withQuery(at.url, { format: this.format, signals: this.signals, maxSamplesPerS: this.maxSamplesPerS });
    let ws: WebSocketLike;
    try {
      ws = this.opts.createSocket ? this.opts.createSocket(url) : (new WebSocket(url) as unknown as WebSocketLike);
      ws.binaryType = "arraybuffer";
    } catch (err) {
      this.scheduleRetry(String(err));
      return;
    }
    this.ws = ws;
    ws.onopen = () => {
      ws.send(JSON.stringify(this.subscribeMessage()));
      this.armStale();
      this.setLink("open", "");
    };
    ws.onmessage = (ev) => {
      this.lastMessageAt = this.timers.now();
      if (this.attempt !== 0 || this.delayMs !== this.initialMs) {
        this.attempt = 0; // a connection that delivers is a good one
        this.delayMs = this.initialMs;
        this.setLink("open", "");
      }
      this.armStale();
      const msg = this.parse(ev.data);
      if (msg) this.opts.onMessage(msg);
    };
    ws.onerror = () => {
      /* a close follows */
    };
    ws.onclose = (ev) => {
      if (this.ws !== ws) return;
      this.ws = null;
      if (ev.code === CLOSE_UNAUTHENTICATED) {
        this.clearTimers();
        this.stopped = true;
        this.setLink("unauthorized", ev.reason || "login required");
        this.opts.onUnauthorized?.();
        return;
      }
      this.scheduleRetry(ev.reason || `closed (${ev.code})`);
    };
  }

  /** A text message as JSON, a binary one as a batch frame; null (counted) when unreadable. */
  private parse(data: unknown): StreamMessage | null {
    if (data instanceof ArrayBuffer || ArrayBuffer.isView(data)) {
      try {
        const batch = decodeBatchFrame(data);
        this.stats.binaryFrames++;
        return batch;
      } catch (e) {
        this.stats.badFrames++;
        this.stats.lastFrameError = e instanceof Error ? e.message : String(e);
        return null;
      }
    }
    this.stats.textMessages++;
    try {
      return JSON.parse(String(data)) as StreamMessage;
    } catch {
      return null;
    }
  }

  private drop(reason: string): void {
    const ws = this.ws;
    this.ws = null;
    if (ws) {
      ws.onclose = ws.onerror = ws.onmessage = ws.onopen = null;
      try {
        ws.close(4000, reason);
      } catch {
        /* already closed */
      }
    }
    this.scheduleRetry(reason);
  }

  /** The next candidate of the cycle after `initialMs`; a new cycle after the backoff. */
  private scheduleRetry(reason: string): void {
    this.clearTimers();
    if (this.stopped) return;
    this.attempt += 1;
    const failed = this.endpoint;
    const why = failed && this.cycle.length > 1 ? `${failed.name}: ${reason}` : reason;
    if (this.cycleIndex + 1 < this.cycle.length) {
      this.cycleIndex++;
      this.setLink("lost", why, this.initialMs);
      this.retryTimer = this.timers.setTimeout(() => this.connect(), this.initialMs);
      return;
    }
    const wait = this.delayMs;
    this.delayMs = Math.min(this.maxMs, this.delayMs * 2);
    this.setLink("lost", why, wait);
    this.retryTimer = this.timers.setTimeout(() => this.newCycle(), wait);
  }
}
