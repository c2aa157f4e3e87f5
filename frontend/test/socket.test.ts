import { describe, expect, it } from "vitest";
import { LiveSocket, type LinkInfo } from "../src/live/socket";
import type { StreamMessage } from "../src/live/frameTypes";
import { FakeSocket, FakeTimers } from "./liveFakes";

function setup() {
  const sockets: FakeSocket[] = [];
  const links: LinkInfo[] = [];
  const messages: StreamMessage[] = [];
  const timers = new FakeTimers();
  let unauthorized = 0;
  const live = new LiveSocket({
    url: "ws://host/api/live",
    signals: ["time_s", "speed_measured_rad_per_s"],
    onMessage: (m) => messages.push(m),
    onLink: (l) => links.push(l),
    onUnauthorized: () => unauthorized++,
    createSocket: (url) => {
      const s = new FakeSocket(url);
      sockets.push(s);
      return s;
    },
    timers,
    initialMs: 500,
    maxMs: 4000,
    staleMs: 3000,
  });
  return { live, sockets, links, messages, timers, unauthorized: () => unauthorized };
}

describe("LiveSocket", () => {
  it("subscribes on open and delivers parsed messages", () => {
    const { live, sockets, messages, links } = setup();
    live.start();
    expect(links.at(-1)!.state).toBe("connecting");
    sockets[0]!.open();
    expect(JSON.parse(sockets[0]!.sent[0]!)).toEqual({
      type: "subscribe",
      signals: ["time_s", "speed_measured_rad_per_s"],
      format: "binary",
      max_samples_per_s: null,
    });
    expect(sockets[0]!.url).toBe("ws://host/api/live?format=binary&signals=time_s,speed_measured_rad_per_s");
    expect(sockets[0]!.binaryType).toBe("arraybuffer");
    sockets[0]!.message({ type: "state", run_id: null, state: {}, health: {}, alarms: [] });
    sockets[0]!.onmessage?.({ data: "not json" }); // ignored
    expect(messages).toHaveLength(1);
    expect(live.info.state).toBe("open");
  });

  it("network loss -> lost, then reconnects by itself with a growing backoff", () => {
    const { live, sockets, links, timers } = setup();
    live.start();
    sockets[0]!.open();
    sockets[0]!.drop(1006);
    expect(live.info).toMatchObject({ state: "lost", attempt: 1, retryInMs: 500 });
    timers.advance(499);
    expect(sockets).toHaveLength(1);
    timers.advance(1);
    expect(sockets).toHaveLength(2);
    sockets[1]!.drop(1006); // the server is still down
    expect(live.info.retryInMs).toBe(1000);
    timers.advance(1000);
    sockets[2]!.drop(1006);
    timers.advance(2000);
    sockets[3]!.drop(1006);
    expect(live.info.retryInMs).toBe(4000); // capped
    timers.advance(4000);
    sockets[4]!.drop(1006);
    expect(live.info.retryInMs).toBe(4000);
    timers.advance(4000);
    // the server is back: a message resets the backoff
    sockets[5]!.open();
    sockets[5]!.message({ type: "hello", run: null });
    expect(live.info).toMatchObject({ state: "open", attempt: 0 });
    sockets[5]!.drop(1001);
    expect(live.info.retryInMs).toBe(500);
    expect(links.some((l) => l.state === "lost")).toBe(true);
  });

  it("a silent connection (no heartbeat) counts as lost", () => {
    const { live, sockets, timers } = setup();
    live.start();
    sockets[0]!.open();
    timers.advance(2000);
    sockets[0]!.message({ type: "state" }); // re-arms the watchdog
    timers.advance(2999);
    expect(live.info.state).toBe("open");
    timers.advance(1);
    expect(live.info.state).toBe("lost");
    expect(sockets[0]!.closed).toBe(4000);
    timers.advance(500);
    expect(sockets).toHaveLength(2);
  });

  it("close code 4401 -> unauthorized, no retry", () => {
    const s = setup();
    s.live.start();
    s.sockets[0]!.open();
    s.sockets[0]!.drop(4401, "login required");
    expect(s.live.info.state).toBe("unauthorized");
    expect(s.unauthorized()).toBe(1);
    s.timers.advance(60_000);
    expect(s.sockets).toHaveLength(1);
  });

  it("stop() closes and never reconnects; subscribe() resends when open", () => {
    const { live, sockets, timers } = setup();
    live.start();
    sockets[0]!.open();
    live.subscribe(["*"]);
    expect(JSON.parse(sockets[0]!.sent[1]!)).toEqual({
      type: "subscribe",
      signals: ["*"],
      format: "binary",
      max_samples_per_s: null,
    });
    live.stop();
    expect(sockets[0]!.closed).toBe(1000);
    timers.advance(60_000);
    expect(sockets).toHaveLength(1);
    expect(live.info.state).toBe("closed");
  });
});

describe("LiveSocket.reconnectNow", () => {
  it("drops the connection with everything queued on it and connects again at once", () => {
    const { live, sockets, messages, links } = setup();
    live.start();
    sockets[0]!.open();
    live.reconnectNow("page 4.0 s behind the stream: dropped the backlog");
    expect(sockets[0]!.closed).toBe(4000);
    expect(sockets[0]!.onmessage).toBeNull(); // what was still queued on it is not handled
    expect(sockets).toHaveLength(2); // no backoff wait
    expect(links.at(-1)!.state).toBe("connecting");
    expect(live.info.attempt).toBe(0); // not a failure: no "link lost" banner
    sockets[1]!.open();
    sockets[1]!.message({ type: "state", run_id: null, state: {}, health: {}, alarms: [] });
    expect(live.info.state).toBe("open");
    expect(messages).toHaveLength(1);
  });
});
