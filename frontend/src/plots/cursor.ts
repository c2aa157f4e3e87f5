/**
 * One time cursor shared by every plot of a page (and the 3D replay), and the shared time
 * view (live, or paused on a fixed window after a zoom).
 *
 * A plot registers a `CursorTarget`; when the pointer moves over one plot it calls
 * `cursor.set(t, itsId)`, and every *other* target is told to show the same time (by its own
 * x scale: plots may show different windows). Listeners (the readout, the 3D replay) hear
 * every change. Re-entrant calls (a target that echoes) are ignored.
 */
export interface CursorTarget {
  readonly id: string;
  showTime(t: number | null): void;
}

export type CursorListener = (t: number | null, source: string | null) => void;

export class TimeCursor {
  private t: number | null = null;
  private readonly targets = new Map<string, CursorTarget>();
  private readonly listeners = new Set<CursorListener>();
  private busy = false;

  get time(): number | null {
    return this.t;
  }

  add(target: CursorTarget): () => void {
    this.targets.set(target.id, target);
    if (this.t !== null) target.showTime(this.t);
    return () => {
      if (this.targets.get(target.id) === target) this.targets.delete(target.id);
    };
  }

  listen(fn: CursorListener): () => void {
    this.listeners.add(fn);
    return () => this.listeners.delete(fn);
  }

  set(t: number | null, source: string | null = null): void {
    if (this.busy) return;
    const value = t === null || !Number.isFinite(t) ? null : t;
    if (value === this.t && source !== null) return;
    this.t = value;
    this.busy = true;
    try {
      for (const [id, target] of this.targets) {
        if (id !== source) target.showTime(value);
      }
      for (const fn of this.listeners) fn(value, source);
    } finally {
      this.busy = false;
    }
  }
}

/** What the plots show along time: following the newest data, or a fixed window. */
export type TimeView =
  | { mode: "live"; windowS: number }
  | { mode: "paused"; t0: number; t1: number; windowS: number };

export type ViewListener = (view: TimeView) => void;

export class TimeViewSync {
  private v: TimeView;
  private readonly listeners = new Set<ViewListener>();

  constructor(windowS: number) {
    this.v = { mode: "live", windowS };
  }

  get view(): TimeView {
    return this.v;
  }

  get live(): boolean {
    return this.v.mode === "live";
  }

  listen(fn: ViewListener): () => void {
    this.listeners.add(fn);
    return () => this.listeners.delete(fn);
  }

  private emit(v: TimeView): void {
    this.v = v;
    for (const fn of this.listeners) fn(v);
  }

  /** A zoom (drag-select) on any plot: every plot shows [t0, t1], and live updates pause. */
  zoom(t0: number, t1: number): void {
    if (!(t1 > t0)) return;
    this.emit({ mode: "paused", t0, t1, windowS: this.v.windowS });
  }

  /** Freeze the current window [t1 - window, t1] (the pause button, or the space bar). */
  pause(newestT: number): void {
    if (this.v.mode === "paused") return;
    this.emit({ mode: "paused", t0: newestT - this.v.windowS, t1: newestT, windowS: this.v.windowS });
  }

  backToLive(): void {
    if (this.v.mode !== "live") this.emit({ mode: "live", windowS: this.v.windowS });
  }

  toggle(newestT: number): void {
    if (this.v.mode === "live") this.pause(newestT);
    else this.backToLive();
  }

  /** The x range to draw given the newest sample time. */
  range(newestT: number): [number, number] {
    if (this.v.mode === "paused") return [this.v.t0, this.v.t1];
    const t1 = Math.max(newestT, this.v.windowS);
    return [t1 - this.v.windowS, t1];
  }
}
