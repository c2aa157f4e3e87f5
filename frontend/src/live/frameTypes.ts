/**
 * The shapes of the scalable live stream: binary batch header, gateway health,
 * `GET /api/live/endpoints`, the subscribe fields `format` and `max_samples_per_s`. They are the
 * pydantic models of `hils.app.schemas.live`, so these are aliases of the types generated from
 * the server's OpenAPI document (src/api/schema.d.ts, `npm run gen:api`), like messages.ts.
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
import type { components } from "../api/schema";
import type { BatchMessage, LiveMessage, SubscribeMessage } from "./messages";

type Schemas = components["schemas"];

/** The 4 bytes a binary batch frame starts with. */
export const FRAME_MAGIC = "HLB1";

/** Wire format of the batches a viewer asks for (`format` of subscribe; "json" by default). */
export type LiveFormat = NonNullable<SubscribeMessage["format"]>;

/**
 * A gateway's health (`gateway` of a batch header and of the state message; absent when the
 * console itself sends): batches per second now and when it keeps up, degraded and why.
 */
export type LiveGateway = Schemas["LiveGateway"];

/** `GET /api/live/endpoints`: the gateways a browser may connect to; none means the console's own `fallback`. */
export type LiveEndpoints = Schemas["LiveEndpoints"];

/** What a client sends: the signals (null: the server's defaults, ["*"]: every column), the format and its decimation. */
export type StreamSubscribe = Required<SubscribeMessage>;

/** The header of a binary batch frame: the JSON batch's fields without its numbers. */
export type BinaryBatchHeader = Schemas["LiveBatchHeader"];

/** A column of a batch: JSON numbers with null, or a typed array with NaN for "not finite". */
export type BatchColumn = ArrayLike<number | null>;

/** A batch as the store takes it, decoded from JSON text or from a binary frame. */
export type StreamBatch = Omit<BatchMessage, "signals"> & { signals: Record<string, BatchColumn> };

/** What the socket delivers to the store. */
export type StreamMessage = Exclude<LiveMessage, BatchMessage> | StreamBatch;
