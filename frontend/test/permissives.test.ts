import { describe, expect, it } from "vitest";
import type { BenchPublic, CampaignPublic, HealthPublic } from "../src/api/types";
import { limitsCheck, permissivesOf } from "../src/components/Permissives";
import type { LiveMessage } from "../src/live/messages";
import { LiveStore } from "../src/live/store";

const NO_ALARMS = { active: 0, latest: [] }; // the server's alarm latch, nothing latched

const bench: BenchPublic = {
  name: "virtual-bench",
  description: "",
  interface: "socketcand",
  channel: "vcan0",
  command_period_s: 0.001,
  heartbeat_period_s: 0.1,
  feedback_timeout_s: 0.02,
  ratings: { torque_Nm: 800, speed_rad_per_s: 230 },
  limit_fields: [],
};
const health: HealthPublic = { status: "ok", version: "0", database: "ok", run_manager: true, scene: true };

function campaign(limits: Record<string, unknown>, mode: "hils" | "simulation" = "hils"): CampaignPublic {
  return {
    id: 1,
    name: "c",
    description: "",
    mode,
    machine: "m",
    cycle: "y",
    document: { campaign: { name: "c" }, limits },
    version: 1,
    created_by: null,
    created_at: "",
    updated_at: "",
  };
}

const NO_PLAN = { duration_s: null, cycle_duration_s: null, phases: [] }; // a run without a plan
const NOW_S = Date.now() / 1000; // server_time_s: the server's clock is the page's

function liveStore(linkOpen: boolean): LiveStore {
  const s = new LiveStore(null);
  if (linkOpen) {
    s.link = { state: "open", attempt: 0, retryInMs: null, reason: "" };
    s.handle({ type: "state", server_time_s: NOW_S, run_id: null, state: {}, health: {}, alarms: [], latch: null, alarm_latch: NO_ALARMS });
  }
  return s;
}

describe("start permissives", () => {
  it("all green: manager up, bench free, link delivering, limits within the rating", () => {
    const checks = permissivesOf({ campaign: campaign({ motor_speed: { trip_rad_per_s: 225 } }), bench, health, store: liveStore(true) });
    expect(checks.map((c) => [c.id, c.ok])).toEqual([
      ["bench", true],
      ["link", true],
      ["limits", true],
    ]);
  });

  it("a limit above the bench rating, a lost link or a busy bench block Start", () => {
    expect(limitsCheck(campaign({ shaft_torque: { trip_Nm: 900 } }), bench)).toMatchObject({ ok: false });
    const store = liveStore(false);
    expect(permissivesOf({ campaign: campaign({}), bench, health, store }).find((c) => c.id === "link")!.ok).toBe(false);
    const busy = liveStore(true);
    busy.handle({ type: "run", run_id: "r1", mode: "hils", columns: ["time_s"], row_rate_hz: 1000, ...NO_PLAN });
    expect(permissivesOf({ campaign: campaign({}), bench, health, store: busy }).find((c) => c.id === "bench")!.ok).toBe(false);
  });

  it("the server's latch blocks Start until the server clears it", () => {
    const store = liveStore(true);
    const latch = {
      run_id: "r1",
      campaign_name: "demo-hils",
      status: "faulted" as const,
      cause: "inverter fault",
      first_trip: { cause: "inverter fault", t_s: 27.5 },
      trips: [],
      bench_faults: { inverter: { code: 8, name: "InjectedFault", meaning: "injected", recovery: "clear it" } },
      ended_at: null,
      count: 1,
      runs: ["r1"],
    };
    // a live trip of the running run shows at once, but only the server's latch blocks
    store.handle({ type: "run", run_id: "r1", mode: "hils", columns: ["time_s"], row_rate_hz: 1000, ...NO_PLAN });
    store.handle({
      type: "state",
      server_time_s: NOW_S,
      run_id: "r1",
      state: { status: "running" },
      health: {},
      alarms: [{ level: "trip", text: "first trip: inverter fault", t_s: 27.5 }],
      latch: null,
      alarm_latch: NO_ALARMS,
    });
    expect(store.liveTrip?.text).toBe("first trip: inverter fault");
    expect(store.latched).toBeNull();
    store.handle({ type: "state", server_time_s: NOW_S, run_id: null, state: { status: "faulted" }, health: {}, alarms: [], latch, alarm_latch: NO_ALARMS });
    expect(store.latched?.text).toContain("inverter fault (run r1, faulted)");
    expect(store.latched?.text).toContain("InjectedFault");
    expect(store.latched?.recovery).toBe("clear it");
    const trip = permissivesOf({ campaign: campaign({}), bench, health, store }).find((c) => c.id === "trip");
    expect(trip?.ok).toBe(false);
    // a reload (hello) shows the same latch; a state without a latch field keeps it
    const other = liveStore(true);
    other.handle({ type: "hello", server_time_s: NOW_S, run: null, batch_hz: 30, samples_per_s: 200, default_signals: [], run_id: null, state: {}, health: {}, alarms: [], latch, alarm_latch: NO_ALARMS });
    expect(other.latched?.run_id).toBe("r1");
    // (the server always sends latch; a state without it, of an older server, must not clear it)
    store.handle({ type: "state", server_time_s: NOW_S, run_id: null, state: {}, health: {}, alarms: [] } as unknown as LiveMessage);
    expect(store.latched).not.toBeNull();
    store.handle({ type: "state", server_time_s: NOW_S, run_id: null, state: {}, health: {}, alarms: [], latch: null, alarm_latch: NO_ALARMS }); // acknowledged
    expect(permissivesOf({ campaign: campaign({}), bench, health, store }).find((c) => c.id === "trip")).toBeUndefined();
  });
});

describe("live store", () => {
  it("fills the ring from batches of the current run and counts missing batches as gaps", () => {
    const s = new LiveStore(null, () => {}, ["time_s", "speed_measured_rad_per_s"]);
    s.handle({ type: "run", run_id: "r1", mode: "hils", columns: ["time_s"], row_rate_hz: 1000, ...NO_PLAN });
    const batch = (seq: number, t0: number) => ({
      type: "batch" as const,
      run_id: "r1",
      seq,
      server_time_s: 10,
      pushed_time_s: 9.98,
      newest_push_s: null,
      rows_in_batch: 25,
      stride: 5,
      signals: { time_s: [t0, t0 + 0.005], speed_measured_rad_per_s: [1, null] },
      min: {},
      max: {},
    });
    s.handle(batch(1, 0));
    s.handle(batch(2, 0.01));
    s.handle(batch(5, 0.5)); // two batches lost
    s.handle({ ...batch(6, 0.6), run_id: "other" }); // not this run: ignored
    expect(s.ring.length).toBe(6);
    expect(s.gapsSeen).toBe(1);
    expect(s.serverLagS).toBeCloseTo(0.02, 6);
    expect(Number.isNaN(s.ring.get(1, 1))).toBe(true);
    s.handle({ type: "run_ended", run_id: "r1", status: "stopped" });
    expect(s.run).toBeNull();
    expect(s.state.status).toBe("stopped");
  });
});
