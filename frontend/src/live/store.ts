/**
 * What the console knows live: the active HILS run, its state, health and alarms, a ring of
 * recent samples for the plots, the link's state, the data's age and the gaps seen.
 *
 * Components re-render on `subscribe` (state messages: a few per second, link changes);
 * sample batches only bump `dataVersion` and wake `onData` listeners, which the plots read
 * once per animation frame — a batch never re-renders the page.
 *
 * Freshness (`status()`, hils live/liveStatus): the data's age on the server's clock
 * (ServerClock: every message carries `server_time_s`), the page's backlog of messages and how
 * far the plots are behind the newest sample. A page that falls more than `CATCH_UP_S` behind
 * the stream drops its backlog (a new connection: the server starts it from the present) and
 * counts a gap; when that keeps happening it says it cannot keep up.
 *
 * The stream (socket.ts): binary batch frames from a live gateway or the console, decimated
 * to what the live plots can draw (`setPlotDemand`: max_samples_per_s from their width and
 * window); the batch rate, the gateway's health and the endpoint in use are in `stream*`.
 */
import type { ApiClient } from "../api/client";
import type { RunEventPublic } from "../api/types";
import { Observable } from "../observable";
import type {
  HelloMessage,
  LiveAlarm,
  LiveAlarmLatch,
  LiveHealth,
  LiveLatch,
  LiveQueue,
  LiveStudy,
  LiveRunInfo,
  LiveRunState,
} from "./messages";
import { ServerClock, dataAgeS } from "./clock";
import { type ConsoleStatus, deriveStatus } from "./liveStatus";
import { RingBuffer } from "./ring";
import { type LinkInfo, LiveSocket, type StreamStats, liveUrl } from "./socket";
import { fetchEndpoints } from "./endpoints";
import type { LiveGateway, StreamBatch, StreamMessage } from "./frameTypes";
import { type LatchedTrip, latchFrom } from "./latch";
import { maxSamplesPerS } from "./sampling";
import { BatchRateMeter } from "./streamHealth";
import { type LiveNote, RunExtrasPoller, noteOf } from "./runExtras";
import { LIVE_SIGNALS } from "./signals";
import { FINAL_STATUSES } from "../api/runStatus";
import type { StepInfo } from "../plots/stepBands";

export { LIVE_SIGNALS } from "./signals";
export { isFinal as isFinalStatus } from "./liveStatus";
export { type LiveNote } from "./runExtras";

export const RING_SECONDS = 60;
const MAX_RING = 1 << 15;
const FINAL = FINAL_STATUSES;
export const CATCH_UP_S = 3; // backlog above this for CATCH_UP_HOLD_MS: drop it (reconnect)
const CATCH_UP_HOLD_MS = 1000; // a burst after one stall drains within this; a page that cannot keep up does not
const CANNOT_KEEP_UP_N = 3; // catch-ups within CANNOT_KEEP_UP_MS: the page says it cannot
const CANNOT_KEEP_UP_MS = 60_000;

export { type LatchedTrip, latchFrom } from "./latch";

export class LiveStore extends Observable {
  run: LiveRunInfo | null = null;
  lastRunId: string | null = null;
  state: LiveRunState = {};
  health: LiveHealth = {};
  alarms: LiveAlarm[] = [];
  link: LinkInfo = { state: "idle", attempt: 0, retryInMs: null, reason: "" };
  samplesPerS = 200;
  streamStride: number | null = null; // stride of the newest batch (rows of the run per sample)
  streamGateway: LiveGateway | null = null; // the gateway's own health (null: none reports itself)
  readonly streamRate = new BatchRateMeter(); // batches per second as this page receives them
  ring: RingBuffer;
  readonly names: readonly string[];
  dataVersion = 0;
  lastBatchAt: number | null = null; // wall ms the newest batch arrived
  lastMessageAt: number | null = null;
  serverLagS: number | null = null; // server_time_s - pushed_time_s of the newest batch
  readonly clock = new ServerClock();
  newestPushS: number | null = null; // server receive time of the newest sample of this run
  catchUps: number[] = []; // local ms of the backlog drops (the newest CANNOT_KEEP_UP_N)
  private behindSince: number | null = null; // local ms the backlog went above CATCH_UP_S
  private drawnT: number | null = null; // newest sample time the plots show (null: not drawing live)
  nowMs: () => number = () => Date.now();
  lastSeq: number | null = null;
  gapsSeen = 0; // dropped/resynced or missing batches
  droppedResyncs = 0;
  latched: LatchedTrip | null = null; // the server's latch
  ackError = "";
  alarmLatch: LiveAlarmLatch = { active: 0, latest: [] }; // the server's alarm latch
  queue: LiveQueue | null = null; // the bench queue (null: not told yet)
  studies: LiveStudy[] | null = null; // the studies on the cluster (null: not told yet, or an older server)
  notes: LiveNote[] = [];
  limits: Record<string, unknown> | null = null; // the active run's campaign limits
  steps: StepInfo[] = []; // the active test run's step table (empty: not a test)
  private socket: LiveSocket | null = null;
  private readonly extras: RunExtrasPoller;
  private readonly dataListeners = new Set<() => void>();

  constructor(
    private readonly api: ApiClient | null = null,
    private readonly onUnauthorized: () => void = () => {},
    names: readonly string[] = LIVE_SIGNALS,
  ) {
    super();
    this.names = names;
    this.ring = new RingBuffer(names, this.capacityFor(this.samplesPerS));
    const client = this.api;
    const getDetail = client ? (id: string) => client.get("/api/runs/{run_id}", { path: { run_id: id } }) : null;
    this.extras = new RunExtrasPoller(getDetail, this, (x) => {
      ({ limits: this.limits, steps: this.steps, notes: this.notes } = x);
      this.changed();
      this.bump();
    });
  }

  private capacityFor(samplesPerS: number): number {
    return Math.min(MAX_RING, Math.max(1024, Math.ceil(samplesPerS * RING_SECONDS)));
  }

  /**
   * Sample period of the stream [s]: stride / row_rate_hz of the newest batch (the server
   * strides each viewer's rows on the run's grid), else 1 / samplesPerS.
   */
  get samplePeriodS(): number {
    const rate = this.run?.row_rate_hz;
    if (this.streamStride && rate && rate > 0) return this.streamStride / rate;
    return 1 / this.samplesPerS;
  }

  /** A time step above this in the data is drawn as a gap [s]. */
  get gapThresholdS(): number {
    return Math.max(0.05, 5 * this.samplePeriodS);
  }

  get active(): boolean {
    return this.run !== null;
  }

  /** The newest sample time, or null. */
  newestT(): number | null {
    const span = this.ring.span();
    return span ? span[1] : null;
  }

  /** Age of the newest sample on the server's clock [s] (null: none of this run yet). */
  dataAgeS(now = this.nowMs()): number | null {
    return dataAgeS(this.clock, this.newestPushS, now);
  }

  /** The live plots report the newest sample time they drew (null: paused or not shown). */
  markDrawn(t: number | null): void {
    this.drawnT = t;
  }

  /** How far the page is behind what it received [s]: message backlog or plots behind. */
  lagS(): number {
    const newest = this.newestT();
    const plots = this.drawnT !== null && newest !== null ? Math.max(0, newest - this.drawnT) : 0;
    return Math.max(plots, this.clock.backlogS);
  }

  get cannotKeepUp(): boolean {
    const now = this.nowMs();
    return this.catchUps.filter((t) => now - t < CANNOT_KEEP_UP_MS).length >= CANNOT_KEEP_UP_N;
  }

  /** What every status cell says now (one derivation: live/liveStatus). */
  status(now = this.nowMs()): ConsoleStatus {
    return deriveStatus({
      link: this.link,
      run: this.run,
      state: this.state,
      health: this.health,
      serverNowS: this.clock.serverNowS(now),
      ageS: this.dataAgeS(now),
      lagS: this.lagS(),
      heartbeatAgeS: this.clock.heartbeatAgeS(now),
      cannotKeepUp: this.cannotKeepUp,
    });
  }

  /** The frames received and those unreadable (the endpoint in use: `link.endpoint`). */
  get streamStats(): StreamStats | null {
    return this.socket?.stats ?? null;
  }

  /**
   * The live plots' width [CSS px] and time window [s]: the decimation this viewer asks of
   * the server (sampling.ts; the socket sends it debounced, and only when it changes).
   */
  setPlotDemand(plotWidthPx: number, windowS: number): void {
    const v = maxSamplesPerS(plotWidthPx, windowS);
    if (v !== null) this.socket?.setMaxSamplesPerS(v);
  }

  onData(fn: () => void): () => void {
    this.dataListeners.add(fn);
    return () => this.dataListeners.delete(fn);
  }

  start(url = liveUrl()): void {
    if (this.socket) return;
    this.socket = new LiveSocket({
      url,
      signals: this.names,
      discover: () => fetchEndpoints(),
      onMessage: (m) => this.handle(m),
      onLink: (l) => {
        if (l.state !== "open") this.clock.reset(); // a new connection measures afresh
        if (l.state === "connecting") this.streamGateway = null; // maybe another gateway
        this.link = l;
        this.changed();
      },
      onUnauthorized: () => this.onUnauthorized(),
    });
    this.socket.start();
  }

  stop(): void {
    this.socket?.stop();
    this.socket = null;
    this.extras.stop();
  }

  /** The newest value of a live column (null: none, or not finite). */
  newest(name: string): number | null {
    const ci = this.names.indexOf(name);
    const n = this.ring.length;
    if (ci < 0 || n === 0) return null;
    const v = this.ring.column(ci, n - 1, n)[0];
    return v !== undefined && Number.isFinite(v) ? v : null;
  }

  /** The trip of the active run as it happens (before the server latches it at the end). */
  get liveTrip(): LiveAlarm | null {
    return this.alarms.find((a) => a.level === "trip") ?? null;
  }

  /** Acknowledge the latched trip on the server (operators); the latch clears when the
   * server says so, for every console at once. */
  async acknowledgeTrip(note = ""): Promise<void> {
    if (!this.api || !this.latched) return;
    this.ackError = "";
    try {
      await this.api.post("/api/runs/{run_id}/acknowledge", {
        path: { run_id: this.latched.run_id },
        body: { note },
      });
    } catch (e) {
      this.ackError = e instanceof Error ? e.message : String(e);
    }
    this.changed();
  }

  addNote(ev: RunEventPublic): void {
    const note = noteOf(ev);
    if (!note) return;
    this.notes = [...this.notes, note];
    this.changed();
    this.bump();
  }

  handle(msg: StreamMessage): void {
    const now = this.nowMs();
    this.lastMessageAt = now;
    if ("server_time_s" in msg && typeof msg.server_time_s === "number") {
      this.clock.observe(msg.server_time_s, now);
      if (this.clock.backlogS <= CATCH_UP_S) this.behindSince = null;
      else if (this.behindSince === null) this.behindSince = now;
      else if (now - this.behindSince >= CATCH_UP_HOLD_MS && this.socket) {
        this.catchUp(now);
        return;
      }
    }
    switch (msg.type) {
      case "hello":
      case "resync":
        this.hello(msg);
        break;
      case "run":
        this.startRun(msg);
        break;
      case "run_ended":
        if (this.run?.run_id === msg.run_id) {
          this.lastRunId = msg.run_id;
          this.run = null;
        }
        this.state = { ...this.state, status: msg.status };
        this.changed();
        break;
      case "state":
        if (msg.gateway !== undefined) this.streamGateway = msg.gateway;
        this.applyLatches(msg);
        this.applyState(msg.state, msg.health, msg.alarms, msg.latch);
        break;
      case "batch":
        this.batch(msg);
        break;
      case "error":
        break;
    }
  }

  /** Drop the backlog: a new connection, which the server starts from the present. */
  private catchUp(now: number): void {
    const behind = this.clock.backlogS;
    this.behindSince = null;
    this.catchUps = [...this.catchUps, now].slice(-CANNOT_KEEP_UP_N);
    this.gapsSeen++;
    this.lastSeq = null;
    this.socket?.reconnectNow(`page ${behind.toFixed(1)} s behind the stream: dropped the backlog`);
    this.changed();
  }

  private hello(msg: HelloMessage): void {
    if (msg.samples_per_s && msg.samples_per_s !== this.samplesPerS) {
      this.samplesPerS = msg.samples_per_s;
      this.ring = new RingBuffer(this.names, this.capacityFor(this.samplesPerS));
    }
    if (msg.type === "resync") {
      this.droppedResyncs++;
      this.gapsSeen++;
      this.lastSeq = null;
    }
    if (msg.run && msg.run.run_id !== this.run?.run_id) this.startRun(msg.run);
    else if (!msg.run && this.run) {
      this.lastRunId = this.run.run_id;
      this.run = null;
    }
    this.applyLatches(msg);
    this.applyState(msg.state, msg.health, msg.alarms, msg.latch);
  }

  /** The alarm latch and the bench queue (the same for every viewer; absent: unchanged). */
  private applyLatches(msg: { alarm_latch?: LiveAlarmLatch; queue?: LiveQueue | null; studies?: LiveStudy[] | null }): void {
    if (msg.alarm_latch) this.alarmLatch = msg.alarm_latch;
    if (msg.queue !== undefined) this.queue = msg.queue;
    if (msg.studies !== undefined) this.studies = msg.studies ?? [];
  }

  /** A study's live progress (null: the server tells none). */
  study(id: number): LiveStudy | null {
    return this.studies?.find((s) => s.id === id) ?? null;
  }

  private startRun(run: LiveRunInfo): void {
    const same = this.run?.run_id === run.run_id;
    const { run_id, mode, columns, row_rate_hz, duration_s, cycle_duration_s, phases } = run;
    this.run = { run_id, mode, columns, row_rate_hz, duration_s, cycle_duration_s, phases };
    if (!same) {
      this.ring.clear();
      this.lastSeq = null;
      this.newestPushS = null;
      this.streamStride = null;
      this.notes = [];
      this.limits = null;
      this.steps = [];
      this.bump();
      this.extras.follow(run.run_id); // and notes written by others within a few seconds
    }
    this.changed();
  }

  private applyState(
    state: LiveRunState,
    health: LiveHealth,
    alarms: LiveAlarm[],
    latch: LiveLatch | null | undefined,
  ): void {
    this.state = state ?? {};
    if (health && Object.keys(health).length) this.health = health;
    else if (this.state.status && FINAL.has(this.state.status)) this.health = { ...this.health };
    this.alarms = alarms ?? [];
    if (latch !== undefined) this.latched = latchFrom(latch);
    this.changed();
  }

  private batch(msg: StreamBatch): void {
    this.streamRate.mark(this.nowMs());
    if (msg.gateway !== undefined) this.streamGateway = msg.gateway;
    if (!this.run || msg.run_id !== this.run.run_id) return;
    this.streamStride = msg.stride;
    if (this.lastSeq !== null && msg.seq > this.lastSeq + 1) this.gapsSeen++;
    this.lastSeq = msg.seq;
    const cols = this.names.map((n) => msg.signals[n]);
    this.ring.pushColumns(cols);
    this.lastBatchAt = this.nowMs();
    this.newestPushS = msg.newest_push_s ?? msg.pushed_time_s ?? msg.server_time_s;
    this.serverLagS =
      msg.pushed_time_s !== null ? Math.max(0, msg.server_time_s - msg.pushed_time_s) : null;
    this.bump();
  }

  private bump(): void {
    this.dataVersion++;
    for (const fn of this.dataListeners) fn();
  }
}
