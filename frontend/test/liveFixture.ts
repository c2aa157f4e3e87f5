// One live tick as the server sends it: a JSON batch message and the same batch as a binary
// frame (src/live/fixtures, written by the backend's encoder: scripts/make_live_frame_fixture.py).
import { readFileSync } from "node:fs";
import type { BatchMessage } from "../src/live/messages";

const dir = new URL("../src/live/fixtures/", import.meta.url);

/** The frame in a fresh ArrayBuffer of its own (what a WebSocket with binaryType "arraybuffer" gives). */
export function frameBytes(): ArrayBuffer {
  const file = readFileSync(new URL("batch-frame.bin", dir));
  const buf = new ArrayBuffer(file.byteLength);
  new Uint8Array(buf).set(file);
  return buf;
}

export function frameJson(): BatchMessage {
  return JSON.parse(new TextDecoder().decode(readFileSync(new URL("batch-frame.json", dir)))) as BatchMessage;
}
