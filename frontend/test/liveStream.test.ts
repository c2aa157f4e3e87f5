import { describe, expect, it } from "vitest";
import { decodeBatchFrame } from "../src/live/binaryFrame";
import type { StreamMessage } from "../src/live/frameTypes";
import { MAX_SAMPLES_PER_S, maxSamplesPerS } from "../src/live/sampling";
import { LiveSocket } from "../src/live/socket";
import { LiveStore } from "../src/live/store";
import { BatchRateMeter, gatewayCell } from "../src/live/streamHealth";
import { FakeSocket, FakeTimers } from "./liveFakes";
import { frameBytes, frameJson } from "./liveFixture";

describe("max_samples_per_s from the plots' width and window", () => {
  it("is about 2 points per pixel column over the window, capped at the hub's 200/s", () => {
    expect(maxSamplesPerS(800, 20)).toBe(80); // 2 x 800 px / 20 s
    expect(maxSamplesPerS(1000, 30)).toBe(67); // 66.7 rounded up: never fewer than 2 per column
    expect(maxSamplesPerS(1200, 10)).toBe(MAX_SAMPLES_PER_S); // 240 asked: the hub sends no more than 200
    expect(maxSamplesPerS(300, 3600)).toBe(1); // at least one per second
    expect(maxSamplesPerS(0, 20)).toBeNull(); // not laid out yet: the server's default
    expect(maxSamplesPerS(800, 0)).toBeNull();
  });
});

function socketSetup(debounceMs = 300) {
  const sockets: FakeSocket[] = [];
  const messages: StreamMessage[] = [];
  const timers = new FakeTimers();
  const live = new LiveSocket({
    url: "ws://host/api/live",
    signals: ["time_s", "torque_measured_Nm"],
    onMessage: (m) => messages.push(m),
    createSocket: (url) => {
      const s = new FakeSocket(url);
      sockets.push(s);
      return s;
    },
    timers,
    debounceMs,
  });
  return { live, sockets, messages, timers };
}

describe("LiveSocket decimation and binary frames", () => {
  it("sends a new max_samples_per_s once it held for the debounce, once", () => {
    const { live, sockets, timers } = socketSetup();
    live.start();
    sockets[0]!.open();
    live.setMaxSamplesPerS(120);
    timers.advance(200);
    live.setMaxSamplesPerS(90); // still resizing: the timer starts again
    timers.advance(200);
    live.setMaxSamplesPerS(90); // the same value again (every draw): does not postpone it
    timers.advance(100);
    expect(sockets[0]!.subscribes().map((m) => m.max_samples_per_s)).toEqual([null, 90]);
    expect(sockets[0]!.subscribes()[1]).toEqual({ type: "subscribe", signals: ["time_s", "torque_measured_Nm"], format: "binary", max_samples_per_s: 90 });
    expect(live.stats.maxSamplesPerS).toBe(90); // the health strip's tooltip says it
    live.setMaxSamplesPerS(90); // unchanged: nothing sent
    timers.advance(1000);
    expect(sockets[0]!.sent).toHaveLength(2);
    // a new connection asks it in its URL and its first subscribe
    sockets[0]!.drop(1006);
    timers.advance(500);
    expect(sockets[1]!.url).toBe("ws://host/api/live?format=binary&max_samples_per_s=90&signals=time_s,torque_measured_Nm");
    sockets[1]!.open();
    expect(sockets[1]!.subscribes()[0]!.max_samples_per_s).toBe(90);
  });

  it("delivers binary frames decoded and JSON text as before; a bad frame is counted, not fatal", () => {
    const { live, sockets, messages } = socketSetup();
    live.start();
    sockets[0]!.open();
    sockets[0]!.binary(frameBytes());
    sockets[0]!.binary(new Uint8Array([1, 2, 3, 4, 5, 6, 7, 8, 9]).buffer);
    sockets[0]!.message(frameJson()); // a server that sends JSON batches still works
    expect(messages.map((m) => m.type)).toEqual(["batch", "batch"]);
    expect(live.stats).toMatchObject({ binaryFrames: 1, badFrames: 1, textMessages: 1 });
    expect(live.stats.lastFrameError).toMatch(/magic/);
    expect(live.info.state).toBe("open");
  });
});

function runMessage(rowRateHz: number) {
  const json = frameJson();
  return {
    type: "run" as const,
    run_id: json.run_id,
    mode: "hils" as const,
    columns: Object.keys(json.signals),
    row_rate_hz: rowRateHz,
    duration_s: 64,
    cycle_duration_s: null,
    phases: [],
  };
}

describe("LiveStore fed a binary batch == fed the same JSON batch", () => {
  const names = Object.keys(frameJson().signals);
  const fed = (batch: StreamMessage) => {
    const s = new LiveStore(null, () => {}, names);
    s.nowMs = () => 5_000;
    s.handle(runMessage(1000));
    s.handle(batch);
    return s;
  };
  const fromJson = fed(frameJson());
  const fromBinary = fed(decodeBatchFrame(frameBytes()));

  it("same samples in the ring: time exactly, the other signals to float32", () => {
    const json = frameJson();
    const n = json.signals.time_s!.length;
    expect(fromBinary.ring.length).toBe(n);
    expect(fromJson.ring.length).toBe(n);
    names.forEach((name, c) => {
      const a = Array.from(fromJson.ring.column(c));
      const b = Array.from(fromBinary.ring.column(c));
      if (name === "time_s") expect(b).toEqual(a);
      else expect(b).toEqual(a.map((v) => (Number.isNaN(v) ? v : Math.fround(v))));
    });
  });

  it("same bookkeeping: seq, data age, server lag, the period of the strided samples", () => {
    for (const key of ["lastSeq", "newestPushS", "serverLagS", "streamStride", "samplePeriodS", "dataVersion"] as const) {
      expect(fromBinary[key], key).toEqual(fromJson[key]);
    }
    const json = frameJson();
    expect(fromBinary.samplePeriodS).toBeCloseTo(json.stride / 1000, 12); // stride rows of a 1 kHz run
    expect(fromBinary.newest(names[1]!)).toBe(fromJson.newest(names[1]!) === null ? null : Math.fround(fromJson.newest(names[1]!)!));
  });

  it("keeps the gateway's health of the frame's header (when the frame has one)", () => {
    const header = decodeBatchFrame(frameBytes()).gateway;
    expect(fromBinary.streamGateway).toEqual(header ?? null);
    expect(fromJson.streamGateway).toBeNull();
  });

  it("a state message's gateway replaces it; a batch of another run is not drawn", () => {
    const s = fed(decodeBatchFrame(frameBytes()));
    const gateway = { name: "gateway-2", rate_hz: 12.4, nominal_rate_hz: 30, degraded: true, reason: "send queue behind: merging ticks" };
    s.handle({ type: "state", server_time_s: 100, run_id: null, state: {}, health: {}, alarms: [], latch: null, alarm_latch: { active: 0, latest: [] }, gateway });
    expect(s.streamGateway).toEqual(gateway);
    const n = s.ring.length;
    s.handle({ ...decodeBatchFrame(frameBytes()), run_id: "another" });
    expect(s.ring.length).toBe(n);
  });
});

describe("stream health: measured batch rate and the gateway's words", () => {
  it("measures the batches per second over the last 2 s", () => {
    const m = new BatchRateMeter();
    expect(m.rateHz(0)).toBe(0);
    for (let t = 0; t <= 3000; t += 1000 / 30) m.mark(t);
    expect(m.rateHz(3000)).toBeCloseTo(30, 0);
    expect(m.rateHz(5500)).toBe(0); // nothing for 2.5 s
  });

  it("says the gateway's name, its rate against nominal and why it is degraded", () => {
    expect(gatewayCell(null)).toBeNull();
    expect(gatewayCell({ name: "gateway-1", rate_hz: 29.7, nominal_rate_hz: 30, degraded: false, reason: null })).toEqual({
      text: "gateway-1 · 29.7/30 batches/s",
      degraded: false,
    });
    expect(gatewayCell({ name: "gateway-2", rate_hz: 7.5, nominal_rate_hz: 30, degraded: true, reason: "merging ticks" })!.text).toBe(
      "gateway-2 degraded: merging ticks · 7.5/30 batches/s",
    );
  });
});
