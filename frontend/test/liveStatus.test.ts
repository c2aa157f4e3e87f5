import { describe, expect, it, vi } from "vitest";
import { ServerClock, dataAgeS } from "../src/live/clock";
import { cyclePhaseAt, deriveStatus, type StatusInputs } from "../src/live/liveStatus";
import type { LiveRunInfo, LiveRunState } from "../src/live/messages";
import { LiveStore } from "../src/live/store";
import { niceTicks, tickLabels } from "../src/plots/ticks";

const NO_ALARMS = { active: 0, latest: [] }; // the server's alarm latch, nothing latched

const open = { state: "open" as const, attempt: 0, retryInMs: null, reason: "" };
const run: LiveRunInfo = {
  run_id: "r1",
  mode: "hils",
  columns: ["time_s"],
  row_rate_hz: 1000,
  duration_s: 32,
  cycle_duration_s: 16,
  phases: [
    { name: "dig", start_s: 0, end_s: 5 },
    { name: "boom-up swing", start_s: 5, end_s: 9 },
    { name: "dump", start_s: 9, end_s: 11 },
    { name: "return swing", start_s: 11, end_s: 16 },
  ],
};

function inputs(over: Partial<StatusInputs>): StatusInputs {
  return {
    link: open,
    run,
    state: { run_id: "r1", status: "running", phase: "running", run_state: 2, run_state_name: "running" },
    health: { feedback_age_ms: 1.2, bench_state: 2, can_rx_rejected: 0, can_tx_errors: 0 },
    serverNowS: 1000,
    ageS: 0.1,
    lagS: 0,
    heartbeatAgeS: 0.2,
    cannotKeepUp: false,
    ...over,
  };
}

describe("server clock", () => {
  it("estimates the server's now from the quickest message and sees a backlog the page cannot", () => {
    const c = new ServerClock();
    // local clock 50 s ahead of the server; deliveries take 20 ms
    c.observe(100.0, (150.0 + 0.02) * 1000);
    c.observe(101.0, (151.0 + 0.02) * 1000);
    expect(c.serverNowS(152_020)).toBeCloseTo(102.0, 6);
    expect(c.backlogS).toBeCloseTo(0, 6);
    // the page fell 6 s behind: it handles the message of server time 102 at local 158.02
    c.observe(102.0, 158_020);
    expect(c.backlogS).toBeCloseTo(6, 6);
    expect(c.serverNowS(158_020)).toBeCloseTo(108.0, 6); // not 102: the age is honest
    // a sample the server received at 101.9 is 6.1 s old, though "it just arrived" here
    expect(dataAgeS(c, 101.9, 158_020)).toBeCloseTo(6.1, 6);
    expect(c.heartbeatAgeS(158_020)).toBeCloseTo(6.0, 6);
    c.reset();
    expect(c.serverNowS(158_020)).toBeNull();
    expect(dataAgeS(c, 101.9, 158_020)).toBeNull();
  });
});

describe("one status for every cell", () => {
  it("green only when the data is fresh; amber above 1 s of age or lag; red above 5 s or link down", () => {
    expect(deriveStatus(inputs({})).link).toMatchObject({ text: "live link up", level: "ok" });
    expect(deriveStatus(inputs({ ageS: 2.5 })).link).toMatchObject({ text: "live data late", level: "warn" });
    expect(deriveStatus(inputs({ lagS: 1.5 })).link.level).toBe("warn");
    expect(deriveStatus(inputs({ lagS: 1.5 })).link.sub).toContain("display 1.5 s behind");
    const stale = deriveStatus(inputs({ ageS: 124 }));
    expect(stale.link).toMatchObject({ text: "live data stale", level: "bad", sub: "age 124 s" });
    const lost = deriveStatus(inputs({ link: { state: "lost", attempt: 1, retryInMs: 1000, reason: "closed" } }));
    expect(lost.link.level).toBe("bad");
    expect(lost.linkUsable).toBe(false);
    expect(deriveStatus(inputs({ heartbeatAgeS: 7 })).link).toMatchObject({ text: "live link silent", level: "bad" });
    expect(deriveStatus(inputs({ cannotKeepUp: true, lagS: 6 })).link.text).toBe("display cannot keep up");
  });

  it("no live run: the link is judged by its heartbeat and an old run's data age is not shown", () => {
    const idle = deriveStatus(
      inputs({ run: null, state: { run_id: "r0", status: "stopped", phase: "ended" }, ageS: 124, health: { bench_state: 2 } }),
    );
    expect(idle.link).toMatchObject({ text: "live link up", level: "ok" });
    expect(idle.link.sub).toContain("no live data");
    expect(idle.run).toMatchObject({ text: "idle (last run stopped)", level: "neutral" });
    expect(idle.can.text).toBe("no run"); // never "–" beside a leftover "bench active"
    expect(idle.can.sub).not.toContain("active");
    expect(idle.streaming).toBe(false);
  });

  it("a starting run shows its phase and seconds, never a green idle", () => {
    const state: LiveRunState = { run_id: "r2", status: "starting", phase: "compiling", phase_since_s: 958, created_s: 940 };
    const st = deriveStatus(inputs({ run: { ...run, run_id: "r2" }, state, ageS: null }));
    expect(st.run.level).toBe("busy");
    expect(st.run.text).toBe("starting: compiling · 42 s");
    expect(st.run.sub).toBe("r2 · 60 s since Start");
    expect(st.starting?.text).toBe("starting: compiling · 42 s (60 s since Start)");
    expect(st.starting?.runId).toBe("r2");
    expect(st.streaming).toBe(false);
    expect(st.can.text).toBe("not yet");
    // before the run streams (bench coming up) the hub has no run yet: still "starting"
    const early = deriveStatus(inputs({ run: null, state: { run_id: "r2", status: "starting", phase: "bench coming up", phase_since_s: 999, created_s: 999 } }));
    expect(early.run.text).toBe("starting: bench coming up · 1 s");
    // the worker runs but has not armed: run state idle, shown as arming
    const arming = deriveStatus(inputs({ state: { run_id: "r1", status: "running", phase: "arming", run_state: 0, run_state_name: "idle", phase_since_s: 997 } }));
    expect(arming.run.text).toBe("starting: arming · 3 s");
    expect(arming.can.text).toMatch(/^alive/); // the bench is active: the CAN cell has a value
  });

  it("the CAN link shows a value whenever a run streams", () => {
    expect(deriveStatus(inputs({})).can.text).toBe("alive (1.2 ms)");
    expect(deriveStatus(inputs({ health: { feedback_age_ms: 35, bench_state: 2 } })).can).toMatchObject({ text: "STALE (35.0 ms)", level: "bad" });
    expect(deriveStatus(inputs({ health: { bench_state: 2 } })).can.text).toBe("no feedback yet");
  });

  it("the cycle phase at a plant time, repetitions wrapping", () => {
    expect(cyclePhaseAt(run, 2)).toBe("dig · cycle 1");
    expect(cyclePhaseAt(run, 16 + 10)).toBe("dump · cycle 2");
    expect(cyclePhaseAt({ ...run, duration_s: 16 }, 6)).toBe("boom-up swing");
    expect(cyclePhaseAt({ ...run, phases: [] }, 6)).toBe("");
  });
});

describe("the live store measures on the server's clock and catches up", () => {
  it("age of the newest sample from the batch's newest_push_s", () => {
    let now = 200_000; // local ms; the server clock equals it here
    const s = new LiveStore(null, () => {}, ["time_s"]);
    s.nowMs = () => now;
    s.link = open;
    s.handle({ type: "run", ...run });
    s.handle({ type: "state", server_time_s: 200, run_id: "r1", state: { status: "running", phase: "running", run_state: 2 }, health: {}, alarms: [], latch: null, alarm_latch: NO_ALARMS });
    const batch = { type: "batch" as const, run_id: "r1", seq: 1, server_time_s: 200, pushed_time_s: 199.97, newest_push_s: 199.99, rows_in_batch: 3, stride: 5, signals: { time_s: [1, 1.005] }, min: {}, max: {} };
    s.handle(batch);
    expect(s.dataAgeS()).toBeCloseTo(0.01, 6);
    now += 2500; // heartbeats keep coming, the rows do not
    s.handle({ type: "state", server_time_s: 202.5, run_id: "r1", state: { status: "running", phase: "running", run_state: 2 }, health: {}, alarms: [], latch: null, alarm_latch: NO_ALARMS });
    expect(s.dataAgeS()).toBeCloseTo(2.51, 6);
    expect(s.status().link).toMatchObject({ text: "live data late", level: "warn" });
    s.markDrawn(0.5); // the plots show t = 0.5 s while 1.005 s arrived
    expect(s.lagS()).toBeCloseTo(0.505, 6);
  });
});

describe("a page that falls behind the stream drops its backlog", () => {
  it("reconnects when the backlog stays above 3 s for a second, not for one drained burst", () => {
    let now = 500_000;
    const s = new LiveStore(null, () => {}, ["time_s"]);
    s.nowMs = () => now;
    const reconnectNow = vi.fn();
    (s as unknown as { socket: unknown }).socket = { reconnectNow, stop() {} };
    s.link = open;
    const state = (serverS: number) =>
      s.handle({ type: "state", server_time_s: serverS, run_id: null, state: {}, health: {}, alarms: [], latch: null, alarm_latch: NO_ALARMS });
    state(500); // on time: the clock's reference
    // one stall of 4 s, then the queue drains in 50 ms: no reconnect
    now = 504_000;
    state(500.25);
    now = 504_050;
    state(504.0);
    expect(reconnectNow).not.toHaveBeenCalled();
    // behind by 4 s and staying behind for more than a second: drop the backlog
    now = 510_000;
    state(506);
    now = 511_100;
    state(507.1);
    expect(reconnectNow).toHaveBeenCalledTimes(1);
    expect(reconnectNow.mock.calls[0]![0]).toMatch(/^page 4\.0 s behind the stream/);
    expect(s.gapsSeen).toBe(1);
    expect(s.cannotKeepUp).toBe(false);
    // it keeps happening: the page says it cannot keep up
    for (let k = 0; k < 2; k++) {
      s.clock.reset();
      state(now / 1000); // a new connection, on time
      now += 5000;
      state(now / 1000 - 4);
      now += 1100;
      state(now / 1000 - 4);
    }
    expect(reconnectNow).toHaveBeenCalledTimes(3);
    expect(s.cannotKeepUp).toBe(true);
    expect(s.status().link.text).toBe("display cannot keep up");
  });
});

describe("axis ticks", () => {
  it("several ticks on the ±850 N m torque axis at the small plot heights of 1280x720", () => {
    for (const px of [50, 66, 90, 140, 300]) {
      const t = niceTicks(-850, 850, px);
      expect(t.length).toBeGreaterThanOrEqual(3);
      expect(t.length).toBeLessThanOrEqual(Math.max(3, Math.floor(px / 22) + 1) + 1);
      expect(t).toContain(0);
    }
    expect(niceTicks(-850, 850, 66)).toEqual([-500, 0, 500]);
    expect(niceTicks(-850, 850, 300, 22)).toEqual([-800, -600, -400, -200, 0, 200, 400, 600, 800]);
  });

  it("nice steps for other ranges, and labels with the decimals the step needs", () => {
    expect(niceTicks(0, 1.6, 80)).toEqual([0, 0.5, 1, 1.5]);
    expect(niceTicks(100, 120, 600, 60)).toEqual([100, 102, 104, 106, 108, 110, 112, 114, 116, 118, 120]);
    expect(tickLabels([-500, 0, 500])).toEqual(["−500", "0", "500"]);
    expect(tickLabels([0, 0.25, 0.5])).toEqual(["0.00", "0.25", "0.50"]);
    expect(tickLabels([-2.5, 0, 2.5])).toEqual(["−2.5", "0.0", "2.5"]);
    expect(niceTicks(1, 1, 100)).toEqual([]);
  });
});
