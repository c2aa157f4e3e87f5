/**
 * Messages of the live WebSocket `/api/live`. They are declared once, as the pydantic models of
 * backend/hils/app/schemas/live.py, which the server builds every message through; the OpenAPI
 * document carries them in `components.schemas` (the socket is no REST path), so these are
 * aliases of the types generated from it (src/api/schema.d.ts, `npm run gen:api`).
 */
import type { components } from "../api/schema";

type Schemas = components["schemas"];

/** A cycle phase of the cycle file, on one repetition's time axis [s]. */
export type CyclePhase = Schemas["LiveCyclePhase"];
/** The run that streams (`run` of hello, and the `run` message). */
export type LiveRunInfo = Schemas["LiveRunInfo"];
/** `state.state` while a run is active (RunManager.live_status), or its few fields once it ended. */
export type LiveRunState = Schemas["LiveRunState"];
/** `health` (hils.app.runs.run_health.RunHealth.health); empty when no HILS run is active. */
export type LiveHealth = Schemas["LiveHealth"];
export type LiveAlarm = Schemas["LiveAlarm"];
/** A bench fault code with its meaning and recovery step (hils.bench.fault_codes). */
export type BenchFault = Schemas["LiveBenchFault"];
/** A trip as the worker records it (hils.realtime.limits.Trip). */
export type LiveTrip = Schemas["LiveTrip"];
/** `latch`: the server's trip latch (hils.app.runs.trip_latch.latched), the same for every viewer. */
export type LiveLatch = Schemas["LiveLatch"];
/** `alarm_latch`: alarms latched until an operator acknowledges them (hils.app.runs.alarm_latch.summary). */
export type LiveAlarmLatch = Schemas["LiveAlarmLatch"];
export type LiveLatchedAlarm = Schemas["LiveLatchedAlarm"];
/** `queue`: the bench queue (hils.app.runs.bench_queue), its state and progress, for every viewer. */
export type LiveQueue = Schemas["LiveQueue"];

/** `studies`: the study running (or cancelling) on the Dask cluster and the last one that ended, the same for every viewer. */
export type LiveStudy = Schemas["LiveStudy"];

/** The first message of a connection, or the same after this viewer was too slow (`resync`). */
export type HelloMessage = Schemas["LiveHello"] | Schemas["LiveResync"];
export type StateMessage = Schemas["LiveState"];
export type RunMessage = Schemas["LiveRunMessage"];
export type RunEndedMessage = Schemas["LiveRunEnded"];
export type BatchMessage = Schemas["LiveBatch"];
export type ErrorMessage = Schemas["LiveError"];

/** What the server sends. */
export type LiveMessage =
  | HelloMessage
  | StateMessage
  | RunMessage
  | RunEndedMessage
  | BatchMessage
  | ErrorMessage;

/** What a client sends: choose the batches' signals. */
export type SubscribeMessage = Schemas["LiveSubscribe"];

/** WebSocket close code of the server for "login required". */
export const CLOSE_UNAUTHENTICATED = 4401;
