/**
 * Column-major ring buffer of live samples: one Float64Array per signal, a fixed capacity,
 * the oldest samples overwritten when full. Time (column 0) must not decrease.
 *
 * `toAligned()` gives what uPlot's `setData` takes: `[time, ...signals]`, oldest first, as
 * fresh (unwrapped) arrays; `window(t0, t1)` gives index bounds for a time window, found by
 * binary search over the wrapped storage.
 */
export class RingBuffer {
  readonly capacity: number;
  readonly names: readonly string[];
  private readonly cols: Float64Array[];
  private head = 0; // index of the next write
  private count = 0;

  constructor(names: readonly string[], capacity: number) {
    if (!Number.isInteger(capacity) || capacity < 2) {
      throw new RangeError(`capacity must be an integer >= 2 (got ${capacity})`);
    }
    if (names.length < 1) throw new RangeError("a ring needs at least the time column");
    this.names = [...names];
    this.capacity = capacity;
    this.cols = this.names.map(() => new Float64Array(capacity));
  }

  get length(): number {
    return this.count;
  }

  clear(): void {
    this.head = 0;
    this.count = 0;
  }

  /** One sample: `values[i]` is column `names[i]`; missing or null values are NaN. */
  push(values: ArrayLike<number | null | undefined>): void {
    const h = this.head;
    for (let c = 0; c < this.cols.length; c++) {
      const v = values[c];
      this.cols[c]![h] = v == null ? NaN : v;
    }
    this.head = (h + 1) % this.capacity;
    if (this.count < this.capacity) this.count++;
  }

  /**
   * Many samples at once, column-major (the live stream's batch shape):
   * `columns[i][k]` is sample k of column `names[i]`. Columns may be missing (NaN).
   */
  pushColumns(columns: ReadonlyArray<ArrayLike<number | null> | undefined>): void {
    const n = columns[0]?.length ?? 0;
    if (n === 0) return;
    // only the newest `capacity` samples can survive
    const start = Math.max(0, n - this.capacity);
    for (let c = 0; c < this.cols.length; c++) {
      const src = columns[c];
      const dst = this.cols[c]!;
      let h = this.head;
      for (let k = start; k < n; k++) {
        const v = src ? src[k] : undefined;
        dst[h] = v == null ? NaN : v;
        h = h + 1 === this.capacity ? 0 : h + 1;
      }
    }
    const written = n - start;
    this.head = (this.head + written) % this.capacity;
    this.count = Math.min(this.capacity, this.count + written);
  }

  /** Storage index of logical sample i (0 = oldest). */
  private at(i: number): number {
    const first = (this.head - this.count + this.capacity) % this.capacity;
    return (first + i) % this.capacity;
  }

  /** Value of column `c` at logical sample `i` (0 = oldest). */
  get(c: number, i: number): number {
    if (i < 0 || i >= this.count) return NaN;
    return this.cols[c]![this.at(i)]!;
  }

  /** Time of the oldest and newest sample, or null when empty. */
  span(): [number, number] | null {
    if (this.count === 0) return null;
    return [this.get(0, 0), this.get(0, this.count - 1)];
  }

  /** First logical index with time >= t (count if none). */
  lowerBound(t: number): number {
    let lo = 0;
    let hi = this.count;
    const time = this.cols[0]!;
    while (lo < hi) {
      const mid = (lo + hi) >>> 1;
      if (time[this.at(mid)]! < t) lo = mid + 1;
      else hi = mid;
    }
    return lo;
  }

  /** Logical index range [start, end) of the samples with t0 <= time <= t1. */
  window(t0: number, t1: number): [number, number] {
    const start = this.lowerBound(t0);
    let end = this.lowerBound(t1);
    while (end < this.count && this.get(0, end) <= t1) end++;
    return [start, end];
  }

  /** Column `c` over logical [start, end), copied out oldest first. */
  column(c: number, start = 0, end = this.count): Float64Array {
    const n = Math.max(0, end - start);
    const out = new Float64Array(n);
    const src = this.cols[c]!;
    const s = this.at(start);
    const firstPart = Math.min(n, this.capacity - s);
    out.set(src.subarray(s, s + firstPart), 0);
    if (firstPart < n) out.set(src.subarray(0, n - firstPart), firstPart);
    return out;
  }

  /** `[time, ...signals]` over logical [start, end) (default: everything), for uPlot. */
  toAligned(start = 0, end = this.count): Float64Array[] {
    return this.cols.map((_, c) => this.column(c, start, end));
  }
}
