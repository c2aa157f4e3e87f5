import { describe, expect, it } from "vitest";
import type { LiveQueue } from "../src/live/messages";
import { LiveStore } from "../src/live/store";
import { liveQueueKey } from "../src/queue/queueKey";

const QUEUE: LiveQueue = {
  state: "running",
  reason: "",
  changed_at: "2026-12-18T03:00:00Z",
  item_id: 4,
  item_index: 1,
  items_total: 2,
  repetition: 1,
  repetitions: 2,
  campaign_name: "short",
  run_id: "r1",
  text: "item 1 of 2, repetition 1 of 2",
  counts: { queued: 1, running: 1, done: 0, stopped: 0 },
};

function state(extra: object) {
  return { type: "state" as const, server_time_s: 100, run_id: null, state: {}, health: {}, alarms: [], latch: null, alarm_latch: { active: 0, latest: [] }, ...extra };
}

describe("the live alarm latch and bench queue", () => {
  it("keeps the alarm latch and the queue of each state message", () => {
    const s = new LiveStore(null, () => {}, ["time_s"]);
    expect(s.alarmLatch.active).toBe(0);
    expect(s.queue).toBeNull();
    const latest = [{ id: 7, run_id: "r1", limit_name: "shaft_torque", text: "shaft_torque: 640 N m above warn 620 N m", t_s: 1.1, count: 2, cleared: false }];
    s.handle(state({ alarm_latch: { active: 3, latest }, queue: QUEUE }));
    expect(s.alarmLatch.active).toBe(3);
    expect(s.alarmLatch.latest?.[0]?.id).toBe(7);
    expect(s.queue?.text).toBe("item 1 of 2, repetition 1 of 2");
    // a message without the queue leaves it; an acknowledgement empties the latch
    s.handle(state({}));
    expect(s.queue?.item_id).toBe(4);
    expect(s.alarmLatch.active).toBe(0);
  });

  it("changes the queue page's key when the queue moves on, not on a heartbeat", () => {
    const s = new LiveStore(null, () => {}, ["time_s"]);
    s.handle(state({ queue: QUEUE }));
    const k1 = liveQueueKey(s);
    s.handle(state({ queue: { ...QUEUE } }));
    expect(liveQueueKey(s)).toBe(k1);
    s.handle(state({ queue: { ...QUEUE, repetition: 2, run_id: "r2", text: "item 1 of 2, repetition 2 of 2" } }));
    expect(liveQueueKey(s)).not.toBe(k1);
  });
});
