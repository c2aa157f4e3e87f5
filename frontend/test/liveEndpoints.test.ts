import { describe, expect, it } from "vitest";
import { connectOrder, fetchEndpoints, toWsUrl, withQuery } from "../src/live/endpoints";
import type { LiveEndpoints } from "../src/live/frameTypes";
import { type LinkInfo, LiveSocket } from "../src/live/socket";
import { FakeSocket, FakeTimers, settle } from "./liveFakes";

const LOC = { protocol: "http:", host: "console:8000" };
const LIST: LiveEndpoints = {
  endpoints: [
    { name: "gateway-1", url: "ws://console:8101/api/live" },
    { name: "gateway-2", url: "ws://console:8102/api/live" },
    { name: "gateway-3", url: "ws://console:8103/api/live" },
  ],
  fallback: "/api/live",
};

describe("where the live socket connects", () => {
  it("resolves relative and http URLs to ws(s)", () => {
    expect(toWsUrl("/api/live", LOC)).toBe("ws://console:8000/api/live");
    expect(toWsUrl("/api/live", { protocol: "https:", host: "hils.example" })).toBe("wss://hils.example/api/live");
    expect(toWsUrl("https://gw:9000/api/live", LOC)).toBe("wss://gw:9000/api/live");
    expect(toWsUrl("ws://gw:8101/api/live", LOC)).toBe("ws://gw:8101/api/live");
  });

  it("one cycle: from a random gateway, the next ones in order, the console's own socket last", () => {
    const names = (r: number) => connectOrder(LIST, "ws://console:8000/api/live", LOC, () => r).map((c) => c.name);
    expect(names(0)).toEqual(["gateway-1", "gateway-2", "gateway-3", "console"]);
    expect(names(0.5)).toEqual(["gateway-2", "gateway-3", "gateway-1", "console"]);
    expect(names(0.999)).toEqual(["gateway-3", "gateway-1", "gateway-2", "console"]);
    const order = connectOrder(LIST, "ws://x/api/live", LOC, () => 0.5);
    expect(order.at(-1)).toEqual({ name: "console", url: "ws://console:8000/api/live" }); // the list's fallback
  });

  it("spreads viewers: each gateway is the first about a third of the time", () => {
    let seed = 12345;
    const lcg = () => {
      seed = (seed * 16807) % 2147483647; // Park-Miller: a fixed, even spread over [0, 1)
      return seed / 2147483647;
    };
    const firsts = new Map<string, number>();
    for (let i = 0; i < 3000; i++) {
      const first = connectOrder(LIST, "", LOC, lcg)[0]!.name;
      firsts.set(first, (firsts.get(first) ?? 0) + 1);
    }
    for (const g of ["gateway-1", "gateway-2", "gateway-3"]) expect(Math.abs(firsts.get(g)! - 1000)).toBeLessThan(100);
  });

  it("no list (older console) or an empty one: the console's own socket only", () => {
    expect(connectOrder(null, "ws://console:8000/api/live", LOC)).toEqual([{ name: "console", url: "ws://console:8000/api/live" }]);
    expect(connectOrder({ endpoints: [], fallback: "/api/live" }, "", LOC).map((c) => c.url)).toEqual(["ws://console:8000/api/live"]);
  });

  it("asks binary frames, the decimation and the signals in the URL", () => {
    expect(withQuery("ws://h/api/live", { format: "binary", signals: ["time_s", "a b"], maxSamplesPerS: 120 })).toBe(
      "ws://h/api/live?format=binary&max_samples_per_s=120&signals=time_s,a%20b",
    );
    expect(withQuery("ws://h/api/live?x=1", { format: "json", signals: null, maxSamplesPerS: null })).toBe("ws://h/api/live?x=1&format=json");
  });

  it("GET /api/live/endpoints: the list, or null for a 404, a bad answer or no answer", async () => {
    const answer = (status: number, body: unknown) => async () => ({ ok: status < 300, status, json: async () => body });
    const asked: string[] = [];
    const ok = await fetchEndpoints(async (url, init) => {
      asked.push(`${url} ${init.credentials}`);
      return answer(200, LIST)();
    });
    expect(ok).toEqual(LIST);
    expect(asked).toEqual(["/api/live/endpoints same-origin"]);
    expect(await fetchEndpoints(answer(404, { detail: "Not Found" }))).toBeNull();
    expect(await fetchEndpoints(answer(200, { endpoints: "gateway-1" }))).toBeNull();
    expect(await fetchEndpoints(answer(200, { endpoints: [] }))).toEqual({ endpoints: [], fallback: "/api/live" });
    expect(await fetchEndpoints(async () => Promise.reject(new TypeError("Failed to fetch")))).toBeNull();
  });
});

function failoverSetup(lists: (LiveEndpoints | null)[]) {
  const sockets: FakeSocket[] = [];
  const links: LinkInfo[] = [];
  const timers = new FakeTimers();
  let asked = 0;
  const live = new LiveSocket({
    url: "ws://console:8000/api/live",
    signals: ["time_s"],
    onMessage: () => {},
    onLink: (l) => links.push(l),
    createSocket: (url) => {
      const s = new FakeSocket(url);
      sockets.push(s);
      return s;
    },
    discover: async () => lists[Math.min(asked++, lists.length - 1)] ?? null,
    location: LOC,
    random: () => 0.5, // gateway-2 first
    timers,
    initialMs: 500,
    maxMs: 4000,
    staleMs: 3000,
  });
  const hosts = () => sockets.map((s) => new URL(s.url.replace(/^ws/, "http")).port);
  return { live, sockets, links, timers, hosts, asked: () => asked };
}

describe("LiveSocket failover over the live gateways", () => {
  it("connects to the random gateway, on a close the next, then the console; shows which", async () => {
    const s = failoverSetup([LIST]);
    s.live.start();
    expect(s.sockets).toHaveLength(0); // asking the list first
    await settle();
    expect(s.hosts()).toEqual(["8102"]);
    expect(s.sockets[0]!.url).toBe("ws://console:8102/api/live?format=binary&signals=time_s");
    s.sockets[0]!.open();
    s.sockets[0]!.message({ type: "hello", run: null });
    expect(s.live.info).toMatchObject({ state: "open", endpoint: "gateway-2", url: "ws://console:8102/api/live" });
    s.sockets[0]!.drop(1006); // gateway-2 dies
    expect(s.live.info).toMatchObject({ state: "lost", retryInMs: 500, endpoint: "gateway-3" });
    expect(s.live.info.reason).toContain("gateway-2");
    s.timers.advance(500);
    expect(s.hosts()).toEqual(["8102", "8103"]);
    s.sockets[1]!.drop(1006); // refused
    s.timers.advance(500);
    s.sockets[2]!.drop(4403, "origin not allowed"); // misconfigured: the next one
    s.timers.advance(500);
    expect(s.hosts()).toEqual(["8102", "8103", "8101", "8000"]); // the console's own socket last
    s.sockets[3]!.open();
    expect(s.live.info).toMatchObject({ state: "open", endpoint: "console" });
    expect(s.asked()).toBe(1);
  });

  it("after the whole cycle failed: the backoff, then the list again from a random gateway", async () => {
    const s = failoverSetup([LIST]);
    s.live.start();
    await settle();
    for (let i = 0; i < 3; i++) {
      s.sockets.at(-1)!.drop(1006);
      s.timers.advance(500);
    }
    expect(s.hosts()).toEqual(["8102", "8103", "8101", "8000"]);
    s.sockets[3]!.drop(1006); // the console too
    expect(s.live.info).toMatchObject({ state: "lost", retryInMs: 500 });
    s.timers.advance(500);
    await settle();
    expect(s.asked()).toBe(2);
    expect(s.hosts().slice(4)).toEqual(["8102"]);
    for (let i = 0; i < 4; i++) {
      s.sockets.at(-1)!.drop(1006);
      s.timers.advance(500);
    }
    expect(s.live.info.retryInMs).toBe(1000); // the second cycle's backoff doubled
    s.timers.advance(500);
    await settle();
    expect(s.hosts()).toHaveLength(9);
  });

  it("a console without the list (404): its own /api/live, retried with the backoff", async () => {
    const s = failoverSetup([null]);
    s.live.start();
    await settle();
    expect(s.sockets[0]!.url).toBe("ws://console:8000/api/live?format=binary&signals=time_s");
    s.sockets[0]!.drop(1006);
    expect(s.live.info.retryInMs).toBe(500);
    s.timers.advance(500);
    await settle();
    s.sockets[1]!.drop(1006);
    expect(s.live.info.retryInMs).toBe(1000);
  });

  it("the list unreachable later: the last one the console answered is used", async () => {
    const s = failoverSetup([LIST, null]);
    s.live.start();
    await settle();
    for (let i = 0; i < 4; i++) {
      s.sockets.at(-1)!.drop(1006);
      s.timers.advance(500);
    }
    await settle();
    expect(s.hosts().slice(4)).toEqual(["8102"]);
  });

  it("catching up (reconnectNow) stays on the same gateway; 4401 stops everything", async () => {
    const s = failoverSetup([LIST]);
    s.live.start();
    await settle();
    s.sockets[0]!.open();
    s.live.reconnectNow("page 4 s behind");
    expect(s.hosts()).toEqual(["8102", "8102"]);
    s.sockets[1]!.drop(4401, "login required");
    expect(s.live.info.state).toBe("unauthorized");
    s.timers.advance(60_000);
    await settle();
    expect(s.sockets).toHaveLength(2);
  });

  it("a list that does not come within 3 s: the console's own socket this cycle", async () => {
    const sockets: FakeSocket[] = [];
    const timers = new FakeTimers();
    const live = new LiveSocket({
      url: "ws://console:8000/api/live",
      signals: null,
      onMessage: () => {},
      createSocket: (url) => {
        const s = new FakeSocket(url);
        sockets.push(s);
        return s;
      },
      discover: () => new Promise(() => {}), // the request hangs
      location: LOC,
      timers,
    });
    live.start();
    timers.advance(2999);
    await settle();
    expect(sockets).toHaveLength(0);
    timers.advance(1);
    await settle();
    expect(sockets.map((s) => s.url)).toEqual(["ws://console:8000/api/live?format=binary"]);
    expect(live.info.endpoint).toBe("console");
  });

  it("stop() while the list is being asked: no connection afterwards", async () => {
    const s = failoverSetup([LIST]);
    s.live.start();
    s.live.stop();
    await settle();
    expect(s.sockets).toHaveLength(0);
    expect(s.live.info.state).toBe("closed");
  });
});
