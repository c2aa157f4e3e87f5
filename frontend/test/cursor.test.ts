import { describe, expect, it } from "vitest";
import { TimeCursor, TimeViewSync } from "../src/plots/cursor";

function target(id: string, log: Array<[string, number | null]>, echo?: TimeCursor) {
  return {
    id,
    showTime(t: number | null) {
      log.push([id, t]);
      echo?.set(t, id); // a plot whose hook fires again: must not loop
    },
  };
}

describe("TimeCursor", () => {
  it("moves every other plot to the time of the one under the pointer", () => {
    const c = new TimeCursor();
    const log: Array<[string, number | null]> = [];
    c.add(target("speed", log));
    c.add(target("torque", log));
    c.add(target("strokes", log));
    c.set(3.25, "torque");
    expect(log).toEqual([
      ["speed", 3.25],
      ["strokes", 3.25],
    ]);
    expect(c.time).toBe(3.25);
  });

  it("tells listeners (readout, 3D replay) and clears when the pointer leaves", () => {
    const c = new TimeCursor();
    const heard: Array<number | null> = [];
    c.listen((t) => heard.push(t));
    c.set(1, "a");
    c.set(null, "a");
    c.set(Number.NaN, "a"); // same as leaving: no repeat
    expect(heard).toEqual([1, null]);
  });

  it("ignores re-entrant echoes", () => {
    const c = new TimeCursor();
    const log: Array<[string, number | null]> = [];
    c.add(target("a", log, c));
    c.add(target("b", log, c));
    c.set(2, "a");
    expect(log).toEqual([["b", 2]]);
  });

  it("shows the current time on a plot added later; removal stops updates", () => {
    const c = new TimeCursor();
    c.set(5, null);
    const log: Array<[string, number | null]> = [];
    const remove = c.add(target("late", log));
    expect(log).toEqual([["late", 5]]);
    remove();
    c.set(6, null);
    expect(log).toHaveLength(1);
  });

  it("a programmatic set (source null) reaches every plot", () => {
    const c = new TimeCursor();
    const log: Array<[string, number | null]> = [];
    c.add(target("a", log));
    c.add(target("b", log));
    c.set(7);
    expect(log.map((x) => x[0])).toEqual(["a", "b"]);
  });
});

describe("TimeViewSync", () => {
  it("follows the newest data while live", () => {
    const v = new TimeViewSync(20);
    expect(v.range(50)).toEqual([30, 50]);
    expect(v.range(3)).toEqual([0, 20]); // a young run fills from the left
  });

  it("a zoom on any plot pauses every plot on that window; back to live resumes", () => {
    const v = new TimeViewSync(20);
    const seen: string[] = [];
    v.listen((view) => seen.push(view.mode));
    v.zoom(12, 14);
    expect(v.live).toBe(false);
    expect(v.range(99)).toEqual([12, 14]);
    v.backToLive();
    expect(v.live).toBe(true);
    expect(v.range(99)).toEqual([79, 99]);
    expect(seen).toEqual(["paused", "live"]);
  });

  it("pause freezes the current window and toggle flips", () => {
    const v = new TimeViewSync(10);
    v.toggle(42);
    expect(v.view).toMatchObject({ mode: "paused", t0: 32, t1: 42 });
    v.toggle(50);
    expect(v.live).toBe(true);
    v.zoom(5, 5); // empty selection: ignored
    expect(v.live).toBe(true);
  });
});
