/** A minimal change notifier and the Preact hook that re-renders a component on its changes. */
import { useEffect, useState } from "preact/hooks";

export class Observable {
  private readonly subs = new Set<() => void>();

  subscribe(fn: () => void): () => void {
    this.subs.add(fn);
    return () => this.subs.delete(fn);
  }

  protected changed(): void {
    for (const fn of [...this.subs]) fn();
  }
}

/** Re-render when `o` changes; returns `o` for convenience. */
export function useObservable<T extends Observable | null>(o: T): T {
  const [, setTick] = useState(0);
  useEffect(() => (o ? o.subscribe(() => setTick((n) => n + 1)) : undefined), [o]);
  return o;
}
