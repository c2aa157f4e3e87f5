/**
 * The console's progress through a test's sequence while it runs: "step n of m: <name> (<kind>)
 * — t / nominal s, about X s left", a bar of the step and a strip of every step (done, playing,
 * to come). The step being played and its time are the live rows' `step_index` and
 * `step_time_s`; names and nominal lengths the run's step table (LiveStore.steps). Re-rendered at
 * most `HZ` times a second from the data (a batch never re-renders the page).
 */
import { useEffect, useState } from "preact/hooks";
import type { LiveStore } from "../live/store";
import { stepProgress } from "../plots/stepBands";

const HZ = 4;

export function StepProgress({ store }: { store: LiveStore }) {
  const [, setTick] = useState(0);
  useEffect(() => {
    let last = 0;
    let timer: ReturnType<typeof setTimeout> | null = null;
    const wake = () => {
      if (timer) return;
      const wait = Math.max(0, last + 1000 / HZ - performance.now());
      timer = setTimeout(() => {
        timer = null;
        last = performance.now();
        setTick((n) => n + 1);
      }, wait);
    };
    const off = store.onData(wake);
    const offState = store.subscribe(wake);
    return () => {
      off();
      offState();
      if (timer) clearTimeout(timer);
    };
  }, [store]);
  if (!store.run) return null;
  const p = stepProgress(store.steps, store.newest("step_index"), store.newest("step_time_s"));
  if (!p) {
    if (!store.steps.length) return null;
    return (
      <div class="step-progress" data-testid="step-progress">
        <span class="step-progress-text">Test of {store.steps.length} steps: waiting for the first step…</span>
      </div>
    );
  }
  return (
    <div class="step-progress" data-testid="step-progress" aria-live="off">
      <span class="step-progress-text" data-testid="step-progress-text">
        {p.text}
      </span>
      <div
        class="progress"
        role="progressbar"
        aria-label={`Step ${p.n} of ${p.m}`}
        aria-valuemin={0}
        aria-valuemax={100}
        aria-valuenow={p.fraction === null ? undefined : Math.round(p.fraction * 100)}
      >
        <span style={{ width: `${((p.fraction ?? 0) * 100).toFixed(1)}%` }} />
      </div>
      {store.steps.length > 1 ? (
        <ol class="step-strip" aria-label="Steps">
          {store.steps.map((s) => (
            <li
              key={s.index}
              class={s.index < p.n - 1 ? "done" : s.index === p.n - 1 ? "now" : ""}
              style={{ flexGrow: Math.max(0.4, s.nominal_s ?? 1) }}
              title={`${s.index + 1} ${s.name} (${s.kind})${s.nominal_s != null ? `, ${s.nominal_s} s` : ""}`}
            >
              {s.index + 1} {s.name}
            </li>
          ))}
        </ol>
      ) : null}
    </div>
  );
}
