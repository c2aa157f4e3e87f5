/**
 * The new shapes of the scalable live stream, declared by hand: they mirror the pydantic models
 * of `hils.app.schemas.live` (binary batch header, gateway health, `GET /api/live/endpoints`,
 * the subscribe fields `format` and `max_samples_per_s`) until `src/api/schema.d.ts` is
 * regenerated from the server's OpenAPI document (`npm run gen:api`); then these become
 * aliases there, in messages.ts, like every other live message.
 *
 * Binary batch frame (a WebSocket binary message; the control messages stay JSON text),
 * little-endian:
 *
 *   offset 0   4 bytes   magic "HLB1"
 *   offset 4   uint32    H = length of the header [bytes]
 *   offset 8   H bytes   header: UTF-8 JSON object (`BinaryBatchHeader`)
 *              zero bytes up to the next offset that is a multiple of 8
 *   then       float64[k]  min of each signal over all rows of the batch (NaN: null), "signals" order
 *              float64[k]  max of each signal
 *              float64[n]  time_s of the n strided rows
 *              float32[n]  each other signal's n strided values, column after column (NaN: not finite)
 */
import type { BatchMessage, LiveMessage, StateMessage } from "./messages";

/** The 4 bytes a binary batch frame starts with. */
export const FRAME_MAGIC = "HLB1";

/** Wire format of the batches a viewer asks for (`format` of subscribe; "json" by default). */
export type LiveFormat = "json" | "binary";

/** A gateway's health (`gateway` of a batch header and of the state message, optional). */
export interface LiveGateway {
  name: string;
  rate_hz: number; // batches per second it sends now [1/s]
  nominal_rate_hz: number; // batches per second it sends when it keeps up [1/s]
  degraded: boolean; // it falls behind: it merges ticks (no row lost at the stride) and sends fewer
  reason: string | null; // why it is degraded
}

/** One live gateway a browser may connect to (`GET /api/live/endpoints`). */
export interface LiveEndpoint {
  name: string; // "gateway-1"
  url: string; // "ws://HOST:8101/api/live"
}

/** `GET /api/live/endpoints`: empty `endpoints` means the console's own `fallback`. */
export interface LiveEndpoints {
  endpoints: LiveEndpoint[];
  fallback: string; // "/api/live"
}

/** What a client sends (extends LiveSubscribe): the signals, the format and its decimation. */
export interface StreamSubscribe {
  type: "subscribe";
  signals: readonly string[] | null; // null: the server's defaults, ["*"]: every column
  format: LiveFormat;
  max_samples_per_s: number | null; // this viewer's decimation [1/s] (null: the hub's samples_per_s)
}

/** The header of a binary batch frame: the JSON batch's fields without its numbers. */
export interface BinaryBatchHeader {
  type: "batch";
  run_id: string;
  seq: number;
  server_time_s: number;
  pushed_time_s: number | null;
  newest_push_s: number | null;
  rows_in_batch: number; // rows that arrived (before striding)
  stride: number;
  rows: number; // n: strided rows in the frame
  signals: string[]; // k names, "time_s" first
  gateway?: LiveGateway | null;
}

/** A column of a batch: JSON numbers with null, or a typed array with NaN for "not finite". */
export type BatchColumn = ArrayLike<number | null>;

/** A batch as the store takes it, decoded from JSON text or from a binary frame. */
export type StreamBatch = Omit<BatchMessage, "signals"> & {
  signals: Record<string, BatchColumn>;
  gateway?: LiveGateway | null;
};

/** The state message, with the gateway's health when a gateway sends it. */
export type StreamState = StateMessage & { gateway?: LiveGateway | null };

/** What the socket delivers to the store. */
export type StreamMessage = Exclude<LiveMessage, BatchMessage | StateMessage> | StreamBatch | StreamState;
